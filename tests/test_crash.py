"""Recordings survive crashes: a SIGKILLed headless run loses at most 0.1 s of simulated data once repaired
(its recorder process writes what it was sent), killing its recorder process with it at most 0.5 s, and SIGTERM
ends a session cleanly (metrics file written, recording verifies as it is)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from app.recording.repair import main as repair_main
from app.recording.repair import verify
from tests.conftest import ROOT

# A headless recorded session as run_session runs it (feedback hooks, clean-stop signal handlers), with an
# operator holding the stick still deflected so it runs until it is stopped.
RUNNER = """
import json, sys
from pathlib import Path
from app.session import stop as shutdown
from app.core.config import SessionConfig
from app.operator.hooks import build_hooks, finish_recording, stop_hook
from app.session.loop import Session
from tests.conftest import ConstantDriver
cfg = SessionConfig(actuators="ideal", duration_s=300.0, record_path=Path(sys.argv[1]))
hooks = build_hooks(cfg)
shutdown.install(stop_hook(hooks))
with Session(cfg, driver=ConstantDriver(enable=True, twist=(0.05, 0, 0, 0, 0, 0.05)), hooks=hooks) as session:
    metrics = session.run()
Path(sys.argv[2]).write_text(json.dumps(metrics))
finish_recording(cfg)  # as run_session ends: compaction writes the footer
"""


def _last_tick_s(log: Path) -> float:
    """Start time [s] of the last tick the command log holds completely."""
    lines = log.read_bytes().split(b"\n")[:-1]  # the last element is empty or a partial line
    return json.loads(lines[-1])["t"] if len(lines) > 1 else -1.0


def _start(tmp_path: Path, until_s: float, new_group: bool = False) -> tuple[subprocess.Popen, Path, Path]:
    rrd, metrics = tmp_path / "run.rrd", tmp_path / "metrics.json"
    proc = subprocess.Popen([sys.executable, "-c", RUNNER, str(rrd), str(metrics)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=new_group)
    log = rrd.with_suffix(".commands.jsonl")
    deadline = time.monotonic() + 120
    while not (log.exists() and _last_tick_s(log) >= until_s):
        assert proc.poll() is None, proc.communicate()[1].decode()[-2000:]
        assert time.monotonic() < deadline, "the session did not get going"
        time.sleep(0.05)
    return proc, rrd, metrics


def _end_s(rrd: Path) -> float:
    from app.recording.read import read_series

    return float(read_series(rrd, ("/telemetry/joints/q",))["/telemetry/joints/q"][0].max())


def _open_by_any_process(path: Path) -> bool:
    """Whether some process still has ``path`` open (Linux: its /proc/PID/fd links)."""
    target = str(path.resolve())
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            fds = os.listdir(f"/proc/{pid}/fd")
        except OSError:  # gone, or not ours to look at
            continue
        for fd in fds:
            try:
                if os.readlink(f"/proc/{pid}/fd/{fd}") == target:
                    return True
            except OSError:
                continue
    return False


def _settled(path: Path, timeout_s: float = 30.0) -> None:
    """Wait until the recorder process finished ``path`` after the loop's death: nobody has it open any more (where
    /proc tells), and it stopped growing. (Growth alone is not enough: on a loaded machine the recorder process
    may pause for over a second before it writes its last block.)"""
    deadline = time.monotonic() + timeout_s
    if os.path.isdir("/proc/self/fd"):
        while _open_by_any_process(path):
            assert time.monotonic() < deadline, f"{path} is still open after {timeout_s:g} s"
            time.sleep(0.05)
    size, still_since = -1, time.monotonic()
    while time.monotonic() - still_since < 1.0:
        assert time.monotonic() < deadline, f"{path} kept growing"
        now = path.stat().st_size
        if now != size:
            size, still_since = now, time.monotonic()
        time.sleep(0.05)


def _repaired_end_s(tmp_path: Path, rrd: Path) -> float:
    assert not verify(rrd)[0]  # no footer: Rerun rejects the raw file
    repaired = tmp_path / "repaired.rrd"
    assert repair_main([str(rrd), "-o", str(repaired)]) == 0
    assert verify(repaired)[0]
    return _end_s(repaired)


def test_kill_9_then_repair_loses_at_most_a_tenth_of_a_second(tmp_path) -> None:
    proc, rrd, _ = _start(tmp_path, until_s=2.0)
    time.sleep(0.5)
    proc.kill()  # SIGKILL of the loop's process: its recorder process writes what it was sent, then ends
    proc.wait(30)
    killed_at = _last_tick_s(rrd.with_suffix(".commands.jsonl")) + 0.01  # end of the last tick it finished
    _settled(rrd)
    end = _repaired_end_s(tmp_path, rrd)
    assert killed_at - 0.1 - 1e-9 <= end <= killed_at + 1e-9, (end, killed_at)


def test_killing_the_loop_and_its_recorder_together_loses_at_most_half_a_second(tmp_path) -> None:
    proc, rrd, _ = _start(tmp_path, until_s=2.0, new_group=True)
    time.sleep(0.5)
    os.killpg(proc.pid, signal.SIGKILL)  # the whole process group, the recorder process with it
    proc.wait(30)
    killed_at = _last_tick_s(rrd.with_suffix(".commands.jsonl")) + 0.01
    _settled(rrd)
    end = _repaired_end_s(tmp_path, rrd)
    assert killed_at - 0.5 - 1e-9 <= end <= killed_at + 1e-9, (end, killed_at)


def test_sigterm_ends_the_session_cleanly(tmp_path) -> None:
    proc, rrd, metrics_file = _start(tmp_path, until_s=1.0)
    proc.terminate()  # SIGTERM
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err.decode()[-2000:]
    metrics = json.loads(metrics_file.read_text())
    assert metrics["end_reason"] == "interrupted" and metrics["stop_signal"] == "SIGTERM"
    assert verify(rrd)[0]  # compacted, footer written: no repair needed
    assert abs(_end_s(rrd) - metrics["sim_time_s"]) < 0.011

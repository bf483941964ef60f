"""Outputs that fail mid-run, and interrupted compaction (issue 15): a disk that fills while a session records
ends the run with an ``output_error`` event and still writes the metrics, which say why; a double Ctrl-C while
the recording is compacted leaves the original, no partial copy and no orphaned ``rerun rrd optimize``.

A full disk is made real with a file-size limit (RLIMIT_FSIZE) on the session's process: the kernel refuses
writes past it (EFBIG), as a full filesystem refuses them (ENOSPC), while the small metrics file still fits.
"""

from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from app.core.errors import OutputError
from app.recording.repair import SignalGuard, _run
from app.session.output_guard import OutputGuard, check_space, describe, free_bytes

ROOT = Path(__file__).resolve().parent.parent
ENV = {**os.environ, "SDL_VIDEODRIVER": "dummy", "RERUN_ANALYTICS": "0"}


def _limited(limit_bytes: int) -> None:
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails with EFBIG instead of a signal
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))


def _run_limited(limit_bytes: int, *flags: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "main.py", "--headless", "--no-progress", "--actuators", "ideal", *flags],
                          cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=240,
                          preexec_fn=lambda: _limited(limit_bytes))


def test_a_recording_whose_disk_fills_ends_the_run_and_the_metrics_say_why(tmp_path) -> None:
    rrd, metrics_path = tmp_path / "s.rrd", tmp_path / "m.json"
    out = _run_limited(1_500_000, "--duration", "30", "--record", str(rrd), "--metrics-out", str(metrics_path))
    assert out.returncode == 1, out.stderr[-2000:]
    assert "Traceback" not in out.stderr
    errors = [line for line in out.stderr.splitlines() if line.startswith("error: ")]
    assert len(errors) == 1 and f"--record {rrd} stopped being written" in errors[0], errors
    metrics = json.loads(metrics_path.read_text())
    assert metrics["end_reason"] == "output_error"
    assert metrics["output_error"] == errors[0].removeprefix("error: ")
    assert any(e["kind"] == "output_error" for e in metrics["events"])
    assert 0 < metrics["sim_time_s"] < 30  # it stopped soon after the recording did, not at the end
    log = rrd.with_suffix(".commands.jsonl").read_text().splitlines()
    assert len(log) - 1 == metrics["control_ticks"]  # the command log kept every tick that ran


def test_a_command_log_whose_disk_fills_ends_the_run_and_the_metrics_say_why(tmp_path) -> None:
    log, metrics_path = tmp_path / "c.jsonl", tmp_path / "m.json"
    out = _run_limited(40_000, "--duration", "30", "--commands-out", str(log), "--metrics-out", str(metrics_path))
    assert out.returncode == 1, out.stderr[-2000:]
    assert "Traceback" not in out.stderr
    assert out.stderr.strip().splitlines()[-1] == (f"error: --commands-out {log} could not be written (File too "
                                                   "large); the session stopped here")
    metrics = json.loads(metrics_path.read_text())
    assert metrics["end_reason"] == "output_error" and "--commands-out" in metrics["output_error"]
    assert metrics["sim_time_s"] < 30


def test_the_guard_reports_a_disk_without_room_naming_the_flag(tmp_path) -> None:
    path = tmp_path / "s.rrd"
    room = free_bytes(path)
    assert room > 0
    assert check_space({"--record": path}, reserve_bytes=room // 2) is None
    message = check_space({"--metrics-out": None, "--record": path}, reserve_bytes=room + 2**30)
    assert message is not None and message.startswith(f"--record {path}: the disk is full")
    guard = OutputGuard({"--record": path}, reserve_bytes=room + 2**30, period_s=1.0)
    assert guard.check(0.5) is None  # not due yet
    assert guard.check(1.0).startswith("--record")
    broken = OutputGuard({"--record": path}, reserve_bytes=0, period_s=1.0)
    assert "stopped being written at 1.00 s: the writer died" in broken.check(1.0, lambda: "the writer died")


def test_a_failed_write_names_its_flag() -> None:
    error = describe(OSError(28, "No space left on device"), "--commands-out", Path("c.jsonl"))
    assert isinstance(error, OutputError)
    assert str(error) == ("--commands-out c.jsonl could not be written (No space left on device); the session "
                          "stopped here")


# -- interrupted compaction -------------------------------------------------------------------------------------
def _optimizers(path: Path) -> list[int]:
    """Process ids of ``rerun rrd optimize`` runs on ``path``."""
    found = []
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"optimize" in cmd and str(path).encode() in cmd:
            found.append(int(pid))
    return found


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux /proc")
def test_a_burst_of_ctrl_c_during_compaction_leaves_the_recording_and_no_orphan(tmp_path) -> None:
    rrd = tmp_path / "s.rrd"
    made = subprocess.run([sys.executable, "main.py", "--headless", "--no-progress", "--actuators", "ideal",
                           "--duration", "5", "--record", str(rrd), "--no-compact"], cwd=ROOT, env=ENV,
                          capture_output=True, timeout=240)
    assert made.returncode == 0
    original = rrd.read_bytes()
    code = ("import sys; from pathlib import Path; from app.core.config import SessionConfig; "
            "from app.operator.hooks import finish_recording; from app.session import stop; "
            "stop.install(stop.StopHook()); finish_recording(SessionConfig(record_path=Path(sys.argv[1]))); "
            "print('finished', flush=True)")
    proc = subprocess.Popen([sys.executable, "-c", code, str(rrd)], cwd=ROOT, env=ENV, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not _optimizers(rrd):
        assert time.monotonic() < deadline and proc.poll() is None, "rerun rrd optimize never started"
        time.sleep(0.002)
    for _ in range(30):  # an impatient operator: Ctrl-C, Ctrl-C, ...
        proc.send_signal(signal.SIGINT)
        time.sleep(0.0005)
    out, err = proc.communicate(timeout=60)
    assert "finished" in out and "compaction interrupted" in err, err[-2000:]
    time.sleep(0.1)
    assert _optimizers(rrd) == []
    assert not rrd.with_suffix(".repairing.rrd").exists()
    assert rrd.read_bytes() == original


def test_a_signal_under_the_guard_kills_the_child_and_is_raised_after_it_was_reaped() -> None:
    timer = threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGINT))
    before = signal.getsignal(signal.SIGINT)
    t0 = time.monotonic()
    with SignalGuard() as guard:
        timer.start()
        with pytest.raises(KeyboardInterrupt):
            _run([sys.executable, "-c", "import time; time.sleep(30)"], 60.0, guard)
        assert guard.signals == ["SIGINT"] and guard.child is None
    assert time.monotonic() - t0 < 10  # the 30 s child was killed, not waited for
    assert signal.getsignal(signal.SIGINT) is before

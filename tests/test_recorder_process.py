"""The recorder in a process of its own (the default): the same recording as a Recorder in the loop, a script that
opens a recorded session at its top level works, errors come back to the loop (a series that changes its
length, a recorder that cannot start, a recorder process that died), and the loop is never far ahead."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from app.core.config import RecordingConfig, SessionConfig
from app.core.errors import ConfigError, OutputError
from app.recording import process
from app.recording.process import RecorderProcess
from app.recording.read import read_series
from app.robot.robot_model import RobotModel
from app.session.loop import Session
from tests.conftest import HMM_URDF, ROOT
from tests.test_recording_frames import _transform_rows

JOINTS = RobotModel(HMM_URDF, "tool").joint_names


def _record(path: Path, in_loop: bool) -> dict:
    cfg = SessionConfig(world="pin_place", actuators="ideal", duration_s=2.0, record_path=path,
                        recording=RecordingConfig(in_loop=in_loop, compact=False))
    with Session(cfg) as session:
        return session.run()


def test_the_recorder_process_writes_what_a_recorder_in_the_loop_writes(tmp_path: Path) -> None:
    apart, inside = tmp_path / "apart.rrd", tmp_path / "inside.rrd"
    _record(apart, in_loop=False)
    _record(inside, in_loop=True)
    a, b = read_series(apart), read_series(inside)
    assert set(a) == set(b) and len(a) > 20
    for path in a:
        np.testing.assert_array_equal(a[path][0], b[path][0], err_msg=path)
        np.testing.assert_array_equal(a[path][1], b[path][1], err_msg=path)
    assert len(a["/telemetry/joints/q"][0]) == 200  # every tick of 2 s at 100 Hz
    # the moving bodies' poses (sent with the tick rows to the recorder process) are the same rows too
    poses_a, poses_b = ({e: sorted(r, key=lambda row: row[0]) for e, r in _transform_rows(f).items()
                         if e.startswith("/world/")} for f in (apart, inside))
    assert poses_a == poses_b and len(poses_a["/world/pin"]) > 1


def test_a_script_that_records_at_its_top_level_runs_once(tmp_path: Path) -> None:
    script = tmp_path / "script.py"
    script.write_text(
        "from pathlib import Path\n"
        "from app.core.config import SessionConfig\n"
        "from app.session.loop import Session\n"
        f"cfg = SessionConfig(actuators='ideal', duration_s=0.5, record_path=Path({str(tmp_path / 's.rrd')!r}))\n"
        "with Session(cfg) as session:\n"
        "    session.run()\n"
        "print('ran')\n")
    out = subprocess.run([sys.executable, str(script)], cwd=ROOT, capture_output=True, text=True, timeout=120,
                         env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split().count("ran") == 1  # the recorder process did not run the script again
    assert len(read_series(tmp_path / "s.rrd", ["/telemetry/joints/q"])["/telemetry/joints/q"][0]) == 50


def _recorder(path: Path) -> RecorderProcess:
    return RecorderProcess(path, HMM_URDF, JOINTS, [])


def test_a_series_that_changes_its_length_is_refused_at_a_later_tick(tmp_path: Path) -> None:
    rec = _recorder(tmp_path / "bad.rrd")
    q = np.zeros(7)
    rec.tick(0.0, q, {"/telemetry/x": np.zeros(2)})
    with pytest.raises(ConfigError, match="/telemetry/x had 2 values per tick"):
        for k in range(1, 1000):  # raised within the lead the loop may have on the recorder process
            rec.tick(0.01 * k, q, {"/telemetry/x": np.zeros(1)})
            time.sleep(0.001)
    assert k * 0.01 <= process.START_LAG_S + process.MAX_LAG_S
    rec.close()  # reported already: not raised again


def test_a_recorder_that_cannot_start_is_an_output_error(tmp_path: Path) -> None:
    (tmp_path / "dir.rrd").mkdir()
    with pytest.raises(OutputError, match=r"--record .*dir\.rrd could not be started"):
        _recorder(tmp_path / "dir.rrd")


def test_a_recorder_process_that_died_is_reported_and_the_loop_goes_on(tmp_path: Path) -> None:
    rec = _recorder(tmp_path / "gone.rrd")
    q = np.zeros(7)
    for k in range(20):
        rec.tick(0.01 * k, q, {"/telemetry/x": np.zeros(2)})
    assert rec.problem(0.002) is None
    os.kill(rec._proc.pid, signal.SIGKILL)
    rec._proc.join(10)
    assert rec.problem(0.002) == "the recorder process ended (exit code -9)"
    for k in range(20, 200):  # nothing blocks: the loop ends the run at its next check
        rec.tick(0.01 * k, q, {"/telemetry/x": np.zeros(2)})
    rec.close()  # the problem was reported already: not raised again

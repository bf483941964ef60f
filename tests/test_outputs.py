"""Output safety: clashing, unwritable or locked output paths are refused before anything runs."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from app.core.errors import ConfigError
from app.recording.outputs import OutputLock, check_outputs, check_writable, write_json_atomic


def test_two_outputs_on_one_file_are_refused(tmp_path) -> None:
    x = tmp_path / "X.json"
    with pytest.raises(ConfigError, match="--record and --metrics-out both name"):
        check_outputs({"--record": x, "--metrics-out": x}, {})


def test_an_output_over_an_input_is_refused(tmp_path) -> None:
    urdf = tmp_path / "A.urdf"
    urdf.write_text("<robot/>")
    with pytest.raises(ConfigError, match="would overwrite --urdf"):
        check_outputs({"--record": urdf}, {"--urdf": urdf}, overwrite=True)
    assert urdf.read_text() == "<robot/>"


def test_an_existing_recording_needs_overwrite(tmp_path) -> None:
    rec = tmp_path / "R.rrd"
    rec.write_bytes(b"RRF2")
    with pytest.raises(ConfigError, match="--overwrite"):
        check_outputs({"--record": rec}, {}, existing_refused=("--record",))
    check_outputs({"--record": rec}, {}, overwrite=True, existing_refused=("--record",))


@pytest.mark.parametrize(("make", "message"), [
    (lambda d: d, "is a folder"),
    (lambda d: Path("/dev/full"), "not a regular file"),
    (lambda d: [(d / "f").write_text("x"), d / "f" / "m.json"][1], "is a file, not a folder"),
])
def test_unwritable_paths_are_named(tmp_path, make, message) -> None:
    with pytest.raises(ConfigError, match=message):
        check_writable(make(tmp_path), "--metrics-out")


def test_a_second_session_on_one_recording_is_refused(tmp_path) -> None:
    rec = tmp_path / "R.rrd"
    code = ("import sys, time; from pathlib import Path; from app.recording.outputs import OutputLock; "
            f"lock = OutputLock(Path({str(rec)!r})); print('held', flush=True); time.sleep(30)")
    root = Path(__file__).resolve().parent.parent
    other = subprocess.Popen([sys.executable, "-c", code], cwd=root, stdout=subprocess.PIPE, text=True)
    try:
        assert other.stdout.readline().strip() == "held"
        with pytest.raises(ConfigError, match="another session is writing it"):
            OutputLock(rec)
    finally:
        other.kill()
        other.wait()
    with OutputLock(rec) as lock:  # free again once the holder is gone
        assert lock.path.exists()
    assert not lock.path.exists()


def test_metrics_are_written_whole_or_not_at_all(tmp_path) -> None:
    path = tmp_path / "m.json"
    write_json_atomic(path, {"a": 1})
    assert json.loads(path.read_text()) == {"a": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["m.json"]
    with pytest.raises(ConfigError, match="could not be written"):
        write_json_atomic(Path("/proc/m.json"), {"a": 2})


def _cli(*argv: str) -> int:
    from app.cli.main import main

    return main(["--headless", "--world", "empty", "--driver", "scripted", "--actuators", "ideal", "--duration", "0.5",
                 "--no-progress", *argv])


def test_the_cli_refuses_clashes_and_existing_recordings_before_running(tmp_path, capsys) -> None:
    x = tmp_path / "X.json"
    assert _cli("--record", str(x), "--metrics-out", str(x)) == 2
    assert "both name" in capsys.readouterr().err and not x.exists()
    rec = tmp_path / "R.rrd"
    assert _cli("--record", str(rec)) == 0
    before = rec.read_bytes()
    assert _cli("--record", str(rec)) == 2
    assert "--overwrite" in capsys.readouterr().err and rec.read_bytes() == before
    assert _cli("--record", str(rec), "--overwrite") == 0
    assert not rec.with_name("R.rrd.lock").exists()
    assert _cli("--driver", "replay", "--replay-from", str(rec), "--record", str(rec), "--overwrite") == 2
    assert "would overwrite --replay-from" in capsys.readouterr().err


def test_an_unusable_metrics_path_fails_before_the_run(tmp_path, capsys) -> None:
    assert _cli("--metrics-out", str(tmp_path)) == 2
    assert "is a folder" in capsys.readouterr().err
    assert _cli("--metrics-out", "/dev/full") == 2
    assert "not a regular file" in capsys.readouterr().err

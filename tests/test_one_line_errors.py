"""Every bad input is a one-line error that names the flag or file and says what to do (issue 15): foreign or
broken URDFs, unwritable outputs, broken or misspelt config files, replay logs of another session, folders
passed for files, and limits that do not fit the arm."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from app.actuation.hydraulics.params import load_config
from app.cli.main import main
from app.control.safety import SafetyLayer
from app.core.command_log import FORMAT, VERSION, read_log
from app.core.errors import ConfigError, ModelError
from app.recording.outputs import OutputLock, write_json_atomic
from app.robot.robot_model import RobotModel
from drivers.gamepad import load_mapping
from tests.conftest import HMM_URDF

RUN = ["--headless", "--duration", "0.02", "--no-progress", "--actuators", "ideal"]


def _one_error_line(capfd) -> str:
    """The run's stderr, which must be exactly one ``error: ...`` line (native libraries' output included; only
    PyBullet's banner, printed once when it is first imported, is left out)."""
    lines = [line for line in capfd.readouterr().err.splitlines()
             if line.strip() and not line.startswith("pybullet build time")]
    assert len(lines) == 1 and lines[0].startswith("error: "), lines
    return lines[0]


# -- URDFs ------------------------------------------------------------------------------------------------------
URDFS = {
    "notes.txt": (b"hello\n", "is not a URDF (no <robot> element"),
    "empty.urdf": (b"", "is not a URDF"),
    "cut.urdf": (HMM_URDF.read_bytes()[:3000], "is not a valid URDF: "),
    "bad_number.urdf": (HMM_URDF.read_bytes().replace(b'velocity="', b'velocity="x', 1),
                        "velocity value (x"),
    "no_child.urdf": (b'<robot name="r"><link name="a"/><joint name="j" type="revolute"><parent link="a"/>'
                      b'<child link="b"/><limit lower="-1" upper="1" velocity="1" effort="1"/></joint></robot>',
                      "child link [b] of joint [j] not found"),
}


@pytest.mark.parametrize("name", list(URDFS))
def test_a_file_that_is_no_usable_urdf_is_a_model_error_naming_it(tmp_path, name: str) -> None:
    content, message = URDFS[name]
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(ModelError, match=r"--urdf .*" + message.replace("(", r"\(").replace("[", r"\[")):
        RobotModel(path, "tool")


def test_a_folder_or_a_missing_urdf_is_named_as_such(tmp_path) -> None:
    with pytest.raises(ModelError, match="is a folder"):
        RobotModel(tmp_path, "tool")
    with pytest.raises(ModelError, match="does not exist"):
        RobotModel(tmp_path / "nope.urdf", "tool")


def test_the_cli_prints_one_line_for_a_broken_urdf_and_nothing_of_the_parser(tmp_path, capfd) -> None:
    path = tmp_path / "cut.urdf"
    path.write_bytes(HMM_URDF.read_bytes()[:3000])
    assert main([*RUN, "--urdf", str(path)]) == 2
    assert f"error: --urdf {path} is not a valid URDF: " in _one_error_line(capfd)


def test_a_valid_urdf_still_loads_and_a_bad_jacobian_frame_is_a_model_error() -> None:
    robot = RobotModel(HMM_URDF, "tool")
    assert robot.n == 7
    with pytest.raises(ModelError, match="'world' or 'tool'"):
        robot.jacobian(robot.home, frame="base")


# -- outputs ----------------------------------------------------------------------------------------------------
@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux /proc")
@pytest.mark.parametrize("flag", ["--record", "--metrics-out", "--commands-out"])
def test_an_output_in_a_folder_where_no_file_can_be_made_is_refused_at_start(flag: str, capfd) -> None:
    assert main([*RUN, flag, "/proc/x.rrd"]) == 2
    assert _one_error_line(capfd) == (f"error: {flag} /proc/x.rrd: no file can be created in /proc (No such file "
                                      "or directory); pass another path")


@pytest.mark.parametrize("flag", ["--record", "--metrics-out", "--commands-out"])
def test_a_device_as_an_output_is_refused_at_start(flag: str, capfd) -> None:
    assert main([*RUN, flag, os.devnull]) == 2
    assert "is not a regular file" in _one_error_line(capfd)


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux /proc")
def test_a_lock_that_cannot_be_made_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match=r"--record /proc/x.rrd: its lock file .* cannot be created"):
        OutputLock(Path("/proc/x.rrd"))


def test_metrics_are_written_with_the_permissions_of_an_ordinary_new_file(tmp_path) -> None:
    path = tmp_path / "m.json"
    write_json_atomic(path, {"a": 1})
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask
    assert json.loads(path.read_text()) == {"a": 1}


# -- config files -----------------------------------------------------------------------------------------------
HYDRAULICS = {
    "not UTF-8": (b"\xff\xfe[fluid]\n", r"is not UTF-8 text \(byte 0\)"),
    "misspelt table": (b"[encoder]\nbits = 12\n", r"unknown table \[encoder\]; did you mean 'encoders'\?"),
    "misspelt key": (b"[encoders]\nbitz = 12\n", r"unknown key \[encoders.bitz\]; did you mean 'bits'\?"),
    "unknown controller": (b"[controllers.pidd]\nkp = 1.0\n", r"unknown table \[controllers.pidd\]; did you mean "),
    "value for a table": (b"fluid = 3\n", r"\[fluid\] must be a table"),
    "unknown top-level key": (b"modle = 'full'\n", r"unknown key \[modle\]; did you mean 'model'\?"),
}


@pytest.mark.parametrize("case", list(HYDRAULICS))
def test_a_broken_or_misspelt_hydraulics_config_is_refused_naming_the_flag(tmp_path, case: str) -> None:
    content, message = HYDRAULICS[case]
    path = tmp_path / "h.toml"
    path.write_bytes(content)
    with pytest.raises(ConfigError, match=r"^--hydraulics-config .*" + message):
        load_config(path)


def test_the_keys_a_hydraulics_config_may_set_are_still_accepted(tmp_path) -> None:
    path = tmp_path / "h.toml"
    path.write_text("model = 'pressure'\n[encoders]\noffset_ticks = [0, 0, 0, 0, 0, 0, 1]\n[valve]\n"
                    "leakage_m3_per_s_pa = 1e-12\n[gripper]\nspeed_mps = 0.2\n[joints.elbow]\ndamping = 5.0\n"
                    "[controllers.pid]\nkp = 3.0\n")
    config = load_config(path)
    assert config["model"] == "pressure" and config["controllers"]["pid"]["kp"] == 3.0
    assert config["user_joints"] == ["elbow"]


def test_the_cli_prints_one_line_for_a_misspelt_hydraulics_table(tmp_path, capfd) -> None:
    path = tmp_path / "h.toml"
    path.write_text("[encoder]\nbits = 12\n")
    assert main(["--headless", "--duration", "0.02", "--no-progress", "--hydraulics-config", str(path)]) == 2
    assert "unknown table [encoder]; did you mean 'encoders'?" in _one_error_line(capfd)


def test_a_gamepad_mapping_that_is_not_utf8_is_a_config_error(tmp_path) -> None:
    path = tmp_path / "pad.toml"
    path.write_bytes(b"\xff\xfe[twist]\n")
    with pytest.raises(ConfigError, match=r"not UTF-8 text at byte 0"):
        load_mapping(str(path))


def test_a_controller_unknown_to_the_registry_is_reported_with_the_ideal_backend_too(capfd) -> None:
    assert main([*RUN, "--controller", "nonsense"]) == 2
    assert "unknown controller 'nonsense'; choose one of:" in _one_error_line(capfd)


def test_a_hydraulics_config_with_the_ideal_backend_is_reported(tmp_path, capfd) -> None:
    path = tmp_path / "h.toml"
    path.write_text("[fluid]\n")
    assert main([*RUN, "--hydraulics-config", str(path)]) == 2
    assert "--hydraulics-config is a flag of --actuators hydraulic" in _one_error_line(capfd)


# -- replay logs ------------------------------------------------------------------------------------------------
def _log(tmp_path: Path, **header: object) -> Path:
    path = tmp_path / "r.commands.jsonl"
    lines = [{"format": FORMAT, "version": VERSION, "stale_after_s": 0.25, "world": "empty", "loop_hz": 100.0,
              "poll_hz": 100.0, "joints": 7, **header}]
    lines += [{"t": 0.01 * k, "c": {"ts": 0.01 * k, "enable": True, "twist": [0.2, 0, 0, 0, 0, 0]}} for k in range(3)]
    path.write_text("\n".join(json.dumps(x) for x in lines) + "\n")
    return path


@pytest.mark.parametrize(("header", "flags", "message"), [
    ({"world": "pin_place"}, [], "was recorded with --world pin_place, this session runs --world empty; pass "
                                 "--world pin_place to replay it"),
    ({}, ["--loop-hz", "50"], "was recorded with --loop-hz 100, this session runs --loop-hz 50; pass --loop-hz 100"),
    ({"poll_hz": 20.0}, [], "was recorded with --poll-hz 20, this session runs --poll-hz 100; pass --poll-hz 20"),
    ({"joints": 6}, [], "was recorded on an arm of 6 joints, this --urdf has 7; pass the original --urdf"),
])
def test_a_replay_log_of_another_session_is_refused_naming_the_flag(tmp_path, capfd, header, flags,
                                                                   message) -> None:
    path = _log(tmp_path, **header)
    assert main([*RUN, "--driver", "replay", "--replay-from", str(path), *flags]) == 2
    assert message in _one_error_line(capfd)


def test_a_replay_log_of_a_matching_session_plays(tmp_path) -> None:
    assert main([*RUN, "--driver", "replay", "--replay-from", str(_log(tmp_path))]) == 0


# -- messages ---------------------------------------------------------------------------------------------------
def test_a_folder_passed_for_a_file_is_named_a_folder(tmp_path, capfd) -> None:
    from app.tools.sweep.spec import load_spec

    for argv in (["review", str(tmp_path)], ["report", str(tmp_path)]):
        assert main(argv) == 2
        assert "is a folder" in _one_error_line(capfd)
    with pytest.raises(ConfigError, match="is a folder"):
        load_spec(tmp_path)
    with pytest.raises(ConfigError, match="is a folder"):
        read_log(tmp_path)


def test_a_sweep_spec_that_is_not_utf8_is_a_config_error(tmp_path) -> None:
    from app.tools.sweep.spec import load_spec

    path = tmp_path / "s.toml"
    path.write_bytes(b"\xff\xfe")
    with pytest.raises(ConfigError, match=r"not UTF-8 text \(byte 0\)"):
        load_spec(path)


def test_a_limit_margin_too_wide_for_the_arm_names_its_flag() -> None:
    lower, upper = np.full(7, -0.2), np.full(7, 0.2)
    with pytest.raises(ConfigError, match=r"^--limit-margin 0.3 rad must lie in \[0, 0.2\) rad"):
        SafetyLayer(lower, upper, np.ones(7), margin_rad=0.3)
    with pytest.raises(ConfigError, match=r"^--sigma-stop \(0.2\) must lie in \[0, --sigma-slow \(0.1\)\)"):
        SafetyLayer(lower, upper, np.ones(7), sigma_slow=0.1, sigma_stop=0.2)

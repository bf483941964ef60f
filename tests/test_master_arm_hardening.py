"""Master-arm input that passes the CRC but must still not move the arm (over a real pty)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from app.core.errors import ConfigError
from drivers.master_arm.calibration import HMM_JOINTS, Calibration, JointCalibration
from drivers.master_arm.faults import parse_fault
from tests.device_rigs import MasterArmLink

POSE = np.array([0.10, -0.20, 0.15, 0.30, -0.10, 0.05, 0.20])  # [rad]


@pytest.fixture
def armed():
    link = MasterArmLink()
    driver = link.driver()
    link.connect(driver)
    link.arm(driver)
    assert link.frame(driver, POSE).enable
    yield link, driver
    driver.disconnect()
    link.close()


def test_a_frame_with_every_encoder_word_invalid_does_not_carry_the_dead_man(armed) -> None:
    link, driver = armed
    link.emulator.faults = tuple(parse_fault(f"cof:{c}") for c in range(7))
    cmd = link.frame(driver, POSE)
    assert not cmd.enable
    assert driver.counters()["untrusted_buttons"] == 1
    link.emulator.faults = ()
    assert link.frame(driver, POSE).enable  # a clean frame again: the held press still counts


def test_one_frame_off_the_sequence_is_dropped(armed) -> None:
    link, driver = armed
    link.emulator.seq = (link.emulator.seq + 30000) % 65536
    link.frame(driver, POSE)
    assert driver.counters()["seq_jumps"] == 1
    assert driver.counters().get("seq_resets", 0) == 0


def test_a_restarted_microcontroller_is_followed_after_two_frames(armed) -> None:
    link, driver = armed
    link.emulator.seq = 0
    link.frame(driver, POSE)  # a jump: held back
    cmd = link.frame(driver, POSE)  # continues it: accepted
    assert driver.counters()["seq_jumps"] == 1
    assert cmd.joint_targets is not None


def test_a_calibration_with_an_absurd_zero_is_refused(tmp_path) -> None:
    with pytest.raises(ConfigError, match="zero_rad"):
        JointCalibration(0, zero_rad=100.0)


def test_two_joints_on_one_encoder_are_refused(tmp_path) -> None:
    joints = {name: {"channel": 0 if i < 2 else i} for i, name in enumerate(HMM_JOINTS)}
    path = tmp_path / "cal.json"
    path.write_text(json.dumps({"version": 1, "joints": joints}))
    with pytest.raises(ConfigError, match=r"channel\(s\) \[0\] drive more than one joint"):
        Calibration.load(path, HMM_JOINTS)


def test_a_non_utf8_calibration_is_a_one_line_error(tmp_path) -> None:
    path = tmp_path / "cal.json"
    path.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(ConfigError, match="cannot read master-arm calibration"):
        Calibration.load(path, HMM_JOINTS)


@pytest.mark.parametrize(("argv", "message"), [
    (["--port", "/dev/null", "--duration", "1"], "cannot open --port /dev/null"),
    (["--rate", "1e9", "--duration", "1"], "--rate must be"),
    (["--duration", "-1"], "--duration must be"),
])
def test_the_emulator_refuses_bad_flags_in_one_line(argv, message, capsys) -> None:
    from drivers.master_arm.emulator import main

    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and err.count("\n") == 0

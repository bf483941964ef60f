"""Serial master arm over a real pseudo-terminal with the device emulator: protocol, faults, watchdog,
calibration, and the slave arm following a scripted master trajectory in the loop."""

from __future__ import annotations

import binascii
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from app.actuation.actuators import ACTUATORS
from app.core.config import SessionConfig
from app.core.errors import ConfigError, DriverError
from app.robot.robot_model import RobotModel
from app.session.loop import Session
from drivers.base import DriverContext, HealthState
from drivers.master_arm import PLUGIN
from drivers.master_arm.calibration import HMM_JOINTS, RAD_PER_COUNT, default_channels
from drivers.master_arm.driver import MasterArmDriver
from drivers.master_arm.emulator import Streamer, main
from drivers.master_arm.faults import parse_fault
from drivers.master_arm.protocol import (
    BUTTON_ACTUATE,
    BUTTON_TOOL,
    COF,
    LIN,
    MAG_DEC,
    MAG_INC,
    OCF,
    Deframer,
    Frame,
    cobs_decode,
    cobs_encode,
    crc16,
    decode_frame,
    encode_frame,
    make_word,
    word_angle_counts,
    word_error,
)
from drivers.master_arm.scripts import SCRIPTS, KeyboardArm
from tests.conftest import HMM_URDF, ROOT
from tests.device_rigs import MasterArmLink

POSE_A = np.array([0.10, -0.20, 0.15, 0.30, -0.10, 0.05, 0.20])  # [rad]
POSE_B = np.array([-0.30, 0.25, -0.20, 0.60, 0.40, -0.35, -0.25])  # [rad]
COUNT_TOL_RAD = RAD_PER_COUNT  # one encoder count of rounding


@pytest.fixture
def link():
    link = MasterArmLink()
    yield link
    link.close()


@pytest.fixture
def armed(link: MasterArmLink):
    """A connected, calibrated driver at POSE_A with the dead-man freshly pressed."""
    driver = link.driver()
    link.connect(driver)
    link.arm(driver)
    cmd = link.frame(driver, POSE_A)
    assert cmd.enable
    np.testing.assert_allclose(cmd.joint_targets, POSE_A, atol=COUNT_TOL_RAD)
    yield link, driver
    driver.disconnect()


# -- protocol -----------------------------------------------------------------------------------------------
def test_crc_matches_the_ccitt_false_check_vector() -> None:
    assert crc16(b"123456789") == 0x29B1 == binascii.crc_hqx(b"123456789", 0xFFFF)


@pytest.mark.parametrize("data", [b"", b"\x00", b"\x00\x00", b"\x11\x00\x22", bytes(range(1, 255)),
                                  bytes(range(1, 256)) * 2, bytes(300)])
def test_cobs_round_trip_never_contains_the_delimiter(data: bytes) -> None:
    encoded = cobs_encode(data)
    assert 0 not in encoded
    assert cobs_decode(encoded) == data


def test_frame_encoder_and_decoder_round_trip() -> None:
    rng = np.random.default_rng(7)
    deframer = Deframer()
    stream, sent = b"", []
    for seq in (0, 1, 255, 256, 65535):
        words = tuple(make_word(int(c)) for c in rng.integers(0, 1024, 7))
        frame = Frame(seq=seq, timestamp_us=int(rng.integers(0, 2**32)), words=words, buttons=BUTTON_ACTUATE)
        wire = encode_frame(frame)
        assert wire[0] == 0 and wire[-1] == 0 and 0 not in wire[1:-1]
        stream += wire
        sent.append(frame)
    assert [decode_frame(b) for b in deframer.feed(stream)] == sent


@pytest.mark.parametrize(("flags", "reason"), [
    (OCF, ""), (OCF | MAG_INC, ""), (OCF | MAG_DEC, ""), (0, "ocf"), (OCF | COF, "cof"), (OCF | LIN, "lin"),
    (OCF | MAG_INC | MAG_DEC, "magnet"),
])
def test_as5040_word_validity(flags: int, reason: str) -> None:
    word = (613 << 6) | flags
    word |= word.bit_count() % 2  # even parity
    assert word_error(word) == reason
    assert word_error(word ^ 1) == "parity"
    assert word_angle_counts(word) == 613


def test_make_word_sets_status_bits_and_even_parity() -> None:
    assert word_error(make_word(1000)) == ""
    assert word_error(make_word(5, cof=True)) == "cof"
    assert word_error(make_word(5, bad_parity=True)) == "parity"
    assert make_word(1024 + 7) >> 6 == 7


@pytest.mark.parametrize("spec", ["bogus", "cof", "cof:9", "crc:2", "parity:1.5", "drop@x"])
def test_bad_fault_specs_are_refused_with_the_syntax(spec: str) -> None:
    with pytest.raises(ConfigError, match="fault"):
        parse_fault(spec)


def test_fault_windows() -> None:
    fault = parse_fault("cof:3@2+0.5")
    assert (fault.kind, fault.arg) == ("cof", 3.0)
    assert [fault.active(t) for t in (1.9, 2.0, 2.4, 2.5)] == [False, True, True, False]


# -- faults through the pty ---------------------------------------------------------------------------------
@pytest.mark.parametrize(("fault", "counter"), [("crc", "bad_crc"), ("flip", None), ("drop", None)])
def test_corrupted_or_lost_frames_are_counted_and_every_joint_holds(armed, fault: str, counter: str | None) -> None:
    link, driver = armed
    link.emulator.faults = (parse_fault(fault),)
    before = driver.counters()
    for _ in range(5):
        cmd = link.frame(driver, POSE_B)
        np.testing.assert_allclose(cmd.joint_targets, POSE_A, atol=COUNT_TOL_RAD)  # held, never POSE_B
    after = driver.counters()
    assert after["frames_ok"] == before["frames_ok"]
    errors = {k: after.get(k, 0) - before.get(k, 0) for k in after if k.startswith("bad_")}
    assert sum(errors.values()) == (0 if fault == "drop" else 5)
    if counter:
        assert errors[counter] == 5
    link.emulator.faults = ()
    cmd = link.frame(driver, POSE_B)
    assert driver.counters()["seq_lost_frames"] - before.get("seq_lost_frames", 0) == 5
    assert cmd.enable
    np.testing.assert_allclose(cmd.joint_targets, POSE_B, atol=COUNT_TOL_RAD)


@pytest.mark.parametrize("fault", ["cof", "parity"])
def test_an_invalid_encoder_word_holds_only_that_joint(armed, fault: str) -> None:
    link, driver = armed
    link.emulator.faults = (parse_fault(f"{fault}:3"),)
    cmd = link.frame(driver, POSE_B)
    expected = POSE_B.copy()
    expected[3] = POSE_A[3]
    np.testing.assert_allclose(cmd.joint_targets, expected, atol=COUNT_TOL_RAD)
    assert cmd.enable
    assert driver.counters()[f"invalid_{fault}"] == 1
    assert driver.counters()["invalid_encoder_3"] == 1


def test_garbage_between_frames_is_counted_and_the_host_resyncs(armed) -> None:
    link, driver = armed
    link.emulator.faults = (parse_fault("garbage"),)
    rejected_before = sum(v for k, v in driver.counters().items() if k.startswith("bad_"))
    for _ in range(20):
        cmd = link.frame(driver, POSE_B)
    counts = driver.counters()
    assert sum(v for k, v in counts.items() if k.startswith("bad_")) > rejected_before
    assert counts.get("seq_lost_frames", 0) == 0  # every frame after the garbage still arrived
    np.testing.assert_allclose(cmd.joint_targets, POSE_B, atol=COUNT_TOL_RAD)


def test_stalled_link_trips_the_watchdog_and_needs_a_fresh_dead_man(armed) -> None:
    link, driver = armed
    time.sleep(driver.stale_after_s + 0.05)
    cmd = driver.poll(time.monotonic(), None)
    assert not cmd.enable and cmd.joint_targets is None
    assert driver.health.state is HealthState.FAULT and "no valid frame" in driver.health.message
    assert driver.counters()["watchdog_trips"] == 1
    assert not link.frame(driver, POSE_B).enable  # link back, dead-man still held: no motion
    assert driver.health.state is HealthState.OK
    assert link.arm(driver).enable


def test_an_encoder_invalid_longer_than_the_watchdog_stops_motion(armed) -> None:
    link, driver = armed
    link.emulator.faults = (parse_fault("cof:5"),)
    deadline = time.monotonic() + driver.stale_after_s + 0.05
    while time.monotonic() < deadline:
        cmd = link.frame(driver, POSE_B)
    assert not cmd.enable
    assert "encoder 5 invalid" in driver.health.message
    assert driver.counters()["watchdog_trips"] == 1


def test_command_time_includes_the_time_a_frame_waited_in_buffers(armed) -> None:
    link, driver = armed
    for _ in range(5):
        link.frame(driver, POSE_A)
    sent_at = link.t_s
    time.sleep(0.04)  # the next frame was taken then, but reaches the host only now (a buffered link)
    cmd = link.send(driver, link.emulator.wire_bytes(sent_at + 0.001))
    age = time.monotonic() - cmd.timestamp_s
    assert 0.03 < age < 0.08
    assert driver.raw_state()["input_age_s"] >= age - 0.01


def test_buttons_map_to_dead_man_and_tool(armed) -> None:
    link, driver = armed
    assert link.frame(driver, buttons=BUTTON_ACTUATE | BUTTON_TOOL).gripper.value == "open"
    assert link.frame(driver, buttons=BUTTON_ACTUATE).gripper.value == "close"
    released = link.frame(driver, buttons=BUTTON_TOOL)
    assert not released.enable and released.gripper.value == "hold"


def test_targets_are_clipped_to_the_slave_limits(link: MasterArmLink) -> None:
    driver = link.driver(lower=-np.full(7, 0.2), upper=np.full(7, 0.2))
    link.connect(driver)
    link.arm(driver)
    cmd = link.frame(driver, POSE_B)
    np.testing.assert_allclose(cmd.joint_targets, np.clip(POSE_B, -0.2, 0.2), atol=COUNT_TOL_RAD)
    driver.disconnect()


# -- calibration --------------------------------------------------------------------------------------------
def test_calibration_refuses_an_unsteady_arm() -> None:
    link = MasterArmLink(script=SCRIPTS["unsteady"])
    driver = link.driver()
    with pytest.raises(DriverError, match=r"not steady.*encoder 1"):
        link.connect(driver)
    assert driver.health.state is HealthState.DISCONNECTED
    link.close()


def test_calibration_is_saved_reused_and_redone_keeping_signs(tmp_path: Path) -> None:
    path = tmp_path / "master.json"
    link = MasterArmLink()
    driver = link.driver(calibration_path=path)
    link.connect(driver)
    saved = json.loads(path.read_text())
    offsets = [saved["joints"][n]["offset_counts"] for n in driver.joint_names]
    np.testing.assert_allclose(offsets, link.emulator.offsets_counts)
    driver.disconnect()
    saved["joints"]["shoulder_yaw"]["sign"] = -1
    path.write_text(json.dumps(saved))

    link.emulator.offsets_counts = tuple(int(o) - 20 for o in offsets)  # magnets moved: the saved zero is 20 off
    reused = link.driver(calibration_path=path)
    link.connect(reused)
    link.arm(reused)
    cmd = link.frame(reused, POSE_A)
    expected = -(round(POSE_A[0] / RAD_PER_COUNT) - 20) * RAD_PER_COUNT  # the saved zero and the edited sign
    assert cmd.joint_targets[0] == pytest.approx(expected, abs=COUNT_TOL_RAD)
    reused.disconnect()

    redone = link.driver(calibration_path=path, recalibrate=True)
    link.pose.angles = np.zeros(7)
    link.connect(redone)
    link.arm(redone)
    cmd = link.frame(redone, POSE_A)
    np.testing.assert_allclose(cmd.joint_targets, POSE_A * np.array([-1, 1, 1, 1, 1, 1, 1]), atol=COUNT_TOL_RAD)
    assert json.loads(path.read_text())["joints"]["shoulder_yaw"]["sign"] == -1
    redone.disconnect()
    link.close()


def test_a_reused_calibration_waits_for_a_valid_reading_of_every_encoder(tmp_path: Path, link: MasterArmLink) -> None:
    path = tmp_path / "master.json"
    first = link.driver(calibration_path=path)
    link.connect(first)
    first.disconnect()
    reused = link.driver(calibration_path=path)
    link.emulator.faults = (parse_fault("cof:2"),)
    link.connect(reused)  # nothing sampled: the saved zero is used
    assert link.arm(reused).joint_targets is None  # encoder 2 never read: no target at all
    link.emulator.faults = ()
    link.arm(reused)
    cmd = link.frame(reused, POSE_A)
    assert cmd.enable
    np.testing.assert_allclose(cmd.joint_targets, POSE_A, atol=COUNT_TOL_RAD)
    reused.disconnect()


def test_a_broken_calibration_file_says_how_to_redo_it(tmp_path: Path, link: MasterArmLink) -> None:
    path = tmp_path / "bad.json"
    path.write_text('{"version": 1, "joints": {"elbow": {}}}')
    with pytest.raises(ConfigError, match="--master-recalibrate"):
        link.connect(link.driver(calibration_path=path))


def test_joints_without_an_encoder_hold_their_home_angle() -> None:
    rail = ("rail", *HMM_JOINTS)
    assert default_channels(rail) == [None, 0, 1, 2, 3, 4, 5, 6]
    assert default_channels(tuple(f"lbr_iiwa_joint_{i}" for i in range(1, 8))) == list(range(7))


# -- connection errors and the plugin ---------------------------------------------------------------------------
def test_a_missing_port_names_what_to_check() -> None:
    driver = MasterArmDriver(("a",), -np.ones(1), np.ones(1), np.zeros(1), port="/dev/does-not-exist")
    with pytest.raises(DriverError, match="emulate master-arm"):
        driver.connect()
    driver.disconnect()


def test_silence_at_connect_is_refused(link: MasterArmLink) -> None:
    driver = link.driver(calibration_s=0.05, connect_timeout_s=0.2)
    with pytest.raises(DriverError, match="fully valid frames"):
        driver.connect()


def test_the_plugin_needs_a_serial_port() -> None:
    ctx = DriverContext(("a",), -np.ones(1), np.ones(1), np.zeros(1))
    with pytest.raises(ConfigError, match="--master-port"):
        PLUGIN.make(ctx)


# -- emulator ---------------------------------------------------------------------------------------------------
def test_emulator_command_line_prints_the_port_and_streams_frames() -> None:
    cmd = [sys.executable, "-m", "drivers.master_arm.emulator", "--duration", "1.5", "--hold", "0.6",
           "--fault", "crc:0.2"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, text=True)
    try:
        port = proc.stdout.readline().split("--master-port ")[1].strip()
        driver = MasterArmDriver(("a", "b"), -np.ones(2), np.ones(2), np.zeros(2), port=port)
        driver.connect()
        time.sleep(0.3)
        driver.poll(time.monotonic(), None)
        counts = driver.counters()
        assert counts["frames_ok"] > 0 and counts["bad_crc"] > 0
        assert 0 < driver.raw_state()["frame_period_s"] < 0.01  # >= 100 Hz by the microcontroller clock
        driver.disconnect()
    finally:
        proc.wait(timeout=10)
    assert proc.returncode == 0


def test_emulator_rejects_a_bad_fault_with_exit_code_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--fault", "nonsense"]) == 2
    assert "KIND[:ARG]" in capsys.readouterr().err


def test_keyboard_arm_keys() -> None:
    arm = KeyboardArm(step_rad=0.1)
    for key in "3++-+ t":
        arm.key(key)
    angles, buttons = arm(0.0, 0.0)
    assert angles[2] == pytest.approx(0.2) and buttons == BUTTON_ACTUATE | BUTTON_TOOL
    arm.key("q")
    assert arm.quit


# -- in the loop ------------------------------------------------------------------------------------------------
FOLLOW_AMPLITUDE_RAD = 0.3
FOLLOW_PERIOD_S = 8.0
# Documented bound on |q_slave - q_master| for a 0.3 rad, 8 s period master motion: a proportional servo of gain K
# [1/s] lags by about A w / K: the loop's ideal-actuator servo (K = 5) 0.047 rad, the hydraulic PID (kp = 4) 0.059.
FOLLOW_ERROR_RAD = {"ideal": 0.06, "hydraulic": 0.08}


def _master_trajectory(t_s: float) -> np.ndarray:
    phase = 2 * math.pi * t_s / FOLLOW_PERIOD_S
    return FOLLOW_AMPLITUDE_RAD * np.sin(phase + np.arange(7)) * np.array([1, 0.8, 1, 1, 1, 1, 1])


@pytest.mark.parametrize("actuators", [a for a in ("ideal", "hydraulic") if a in ACTUATORS])
def test_slave_arm_follows_a_scripted_master_trajectory(actuators: str) -> None:
    robot = RobotModel(HMM_URDF, "tool")
    link = MasterArmLink()
    driver = MasterArmDriver(tuple(robot.joint_names), robot.lower, robot.upper, robot.home, port=link.port.name)
    cfg = SessionConfig(driver="master_arm", actuators=actuators, controller="pid", duration_s=6.0)
    streamer = Streamer(link.emulator, link.port).start()
    try:
        session = Session(cfg, driver=driver)
    finally:
        streamer.stop()
    worst = np.zeros(7)
    with session:
        link.pose.buttons = 0
        for tick in range(600):
            t = session.time_s
            link.pose.angles = _master_trajectory(t) - _master_trajectory(0.0)
            link.pose.buttons = BUTTON_ACTUATE if tick >= 2 else 0
            link.port.write(link.emulator.wire_bytes(streamer.elapsed_s))
            assert link.port.wait_readable(1.0)
            obs = session.tick()
            if obs.time_s > 1.5:
                worst = np.maximum(worst, np.abs(obs.q - link.pose.angles))
    assert driver.counters().get("watchdog_trips", 0) == 0
    print(f"worst follow error with {actuators} [rad]", np.round(worst, 4))
    assert np.all(worst < FOLLOW_ERROR_RAD[actuators]), worst

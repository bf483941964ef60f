"""Master-arm downlink: the byte format firmware authors implement, the force-feedback law, the emulated
microcontroller's reading of it, and (over a real pty) the LED following the lights and the wall rising."""

from __future__ import annotations

import itertools
import math
import subprocess
import sys
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app.core.errors import ConfigError
from app.core.feedback import Feedback, LightState
from drivers.master_arm.downlink import (
    DOWNLINK_SIZE,
    FLAG_BITS,
    FORCE_FULL_SCALE,
    DownlinkFrame,
    DownlinkWriter,
    decode_downlink,
    encode_downlink,
)
from drivers.master_arm.driver import MasterArmDriver
from drivers.master_arm.emulator import PtyPort
from drivers.master_arm.force_feedback import ForceFeedbackLaw
from drivers.master_arm.monitor import DownlinkMonitor, describe
from drivers.master_arm.protocol import FrameError, cobs_decode
from drivers.master_arm.scripts import KeyboardArm
from tests.conftest import ROOT
from tests.device_rigs import MasterArmLink

VECTOR = DownlinkFrame(seq=1, interface=2, rgb=(255, 140, 0), manipulator=2, forces=(0, 16384, -32767, 0, 0, 0, 0),
                       flags=FLAG_BITS["force_feedback"] | FLAG_BITS["limiter"], severity=128)
VECTOR_PAYLOAD = "01 01 00 02 ff 8c 00 02 00 00 00 40 01 80 00 00 00 00 00 00 00 00 11 80 65 43"
VECTOR_WIRE = "00 03 01 01 04 02 ff 8c 02 02 01 01 04 40 01 80 01 01 01 01 01 01 01 05 11 80 65 43 00"
LOWER, UPPER = np.full(3, -1.0), np.full(3, 1.0)  # [rad]


# -- the byte format --------------------------------------------------------------------------------------------
def test_the_documented_test_vector() -> None:
    wire = encode_downlink(VECTOR)
    assert wire.hex(" ") == VECTOR_WIRE
    assert cobs_decode(wire[1:-1]).hex(" ") == VECTOR_PAYLOAD and len(cobs_decode(wire[1:-1])) == DOWNLINK_SIZE
    assert decode_downlink(wire[1:-1]) == VECTOR


@pytest.mark.parametrize(("offset", "kind"), [(24, "crc"), (0, "version")])
def test_a_corrupted_downlink_frame_is_refused_by_kind(offset: int, kind: str) -> None:
    from drivers.master_arm.protocol import cobs_encode, crc16

    payload = bytearray(bytes.fromhex(VECTOR_PAYLOAD))
    payload[offset] ^= 0x40
    if kind == "version":  # a well-formed frame of another version
        payload[-2:] = crc16(bytes(payload[:-2])).to_bytes(2, "little")
    with pytest.raises(FrameError) as err:
        decode_downlink(cobs_encode(bytes(payload)))
    assert err.value.kind == kind


def test_out_of_range_fields_are_refused_naming_the_valid_values() -> None:
    with pytest.raises(ConfigError, match="off"):
        DownlinkFrame(seq=0, interface=7)
    with pytest.raises(ConfigError, match="32767"):
        DownlinkFrame(seq=0, forces=(40000, 0, 0, 0, 0, 0, 0))


# -- the law ----------------------------------------------------------------------------------------------------
def test_the_wall_rises_toward_a_limit_and_pushes_away_from_it() -> None:
    law = ForceFeedbackLaw(wall_width_deg=10.0, wall_stiffness_nm_per_rad=1.0, wall_damping_nms_per_rad=0.0,
                           max_torque_nm=10.0)
    edge = 1.0 - math.radians(10.0)
    taus = [law.torques(True, np.array([q, -q, 0.0]), np.zeros(3), LOWER, UPPER) for q in (0.5, edge, 0.9, 1.0, 1.1)]
    upper_side = [t[0] for t in taus]
    assert upper_side[0] == upper_side[1] == 0.0  # no wall outside the last 10 degrees
    assert upper_side[2] > upper_side[3] > upper_side[4]  # more negative (away from the upper limit) deeper in
    assert upper_side[3] == pytest.approx(-math.radians(10.0))
    assert [t[1] for t in taus] == pytest.approx([-t for t in upper_side])  # mirrored at the lower limit
    assert all(t[2] == 0.0 for t in taus)


def test_the_damper_resists_only_motion_into_the_wall() -> None:
    law = ForceFeedbackLaw(wall_stiffness_nm_per_rad=0.0, wall_damping_nms_per_rad=0.5, max_torque_nm=10.0)
    q = np.array([0.95, 0.95, 0.0])
    tau = law.torques(True, q, np.array([0.4, -0.4, 0.4]), LOWER, UPPER)
    assert tau == pytest.approx([-0.2, 0.0, 0.0])


def test_contact_maps_through_the_jacobian_transpose_and_everything_saturates() -> None:
    law = ForceFeedbackLaw(contact_scale=0.1, max_torque_nm=0.5)
    jac = np.zeros((6, 3))
    jac[0, 0], jac[2, 1], jac[5, 2] = 2.0, 1.0, 1.0  # joint 0 moves the tool along x, 1 along z, 2 turns it about z
    wrench = np.array([1.0, 0.0, -100.0, 0.0, 0.0, 3.0])  # [N, N m]
    tau = law.torques(True, np.zeros(3), np.zeros(3), LOWER, UPPER, jac, wrench)
    assert tau == pytest.approx([0.2, -0.5, 0.3])  # 0.1 * J^T w, joint 1 saturated at -0.5 N m
    assert law.fractions(tau) == pytest.approx([0.4, -1.0, 0.6])


def test_no_force_with_the_dead_man_released_or_from_garbage() -> None:
    law = ForceFeedbackLaw()
    q = np.array([0.99, np.nan, np.inf])
    assert not law.torques(False, q, np.zeros(3), LOWER, UPPER).any()
    tau = law.torques(True, q, np.array([np.nan, 1.0, 1.0]), LOWER, UPPER, np.full((6, 3), np.nan), np.ones(6))
    assert tau[0] < 0 and tau[1] == tau[2] == 0.0
    assert not law.contact(np.ones((6, 2)), np.ones(6), 3).any()  # a Jacobian of the wrong shape is ignored


@pytest.mark.parametrize("field", ["wall_width_deg", "max_torque_nm", "contact_scale", "wall_damping_nms_per_rad"])
def test_bad_gains_are_refused_naming_the_field(field: str) -> None:
    with pytest.raises(ConfigError, match=field):
        ForceFeedbackLaw(**{field: -1.0})
    with pytest.raises(ConfigError, match=field):
        ForceFeedbackLaw(**{field: math.nan})


# -- the writer and the device side -----------------------------------------------------------------------------
def receive(port: PtyPort, monitor: DownlinkMonitor, n: int) -> list[DownlinkFrame]:
    """Read the pty's master end until ``n`` valid frames arrived (at most 1 s)."""
    frames: list[DownlinkFrame] = []
    deadline = time.monotonic() + 1.0
    while len(frames) < n and time.monotonic() < deadline:
        frames += monitor.feed(port.read())
        time.sleep(0.001)
    return frames


def test_the_writer_is_rate_limited_and_never_blocks_on_a_full_port() -> None:
    port = PtyPort()
    try:
        import serial

        host = serial.serial_for_url(port.name, timeout=0, write_timeout=0)
        writer, monitor = DownlinkWriter(rate_hz=50.0), DownlinkMonitor()
        frame = encode_downlink(VECTOR)
        assert writer.send(host, frame, t_s=0.0) and not writer.send(host, frame, t_s=0.01)  # 20 ms apart at most
        assert writer.send(host, frame, t_s=0.02)
        assert [f.seq for f in receive(port, monitor, 2)] == [1, 1] and monitor.counts["frames_ok"] == 2
        sent = 0
        for i in range(3000):  # nobody reads: the pty fills, and every send still returns at once
            sent += writer.send(host, frame, t_s=1.0 + 0.02 * i)
        assert writer.counts["downlink_dropped"] > 0 and sent < 3000
        time.sleep(0.05)
        while data := port.read():  # what arrived are whole frames: none torn by a partial write
            monitor.feed(data)
        assert not any(k.startswith("bad_") for k in monitor.counts)
        host.close()
    finally:
        port.close()


def test_the_monitor_counts_garbage_and_forgets_old_frames() -> None:
    monitor = DownlinkMonitor(timeout_s=0.1)
    wire = encode_downlink(VECTOR)
    bad = bytearray(wire)
    bad[5] ^= 0x01
    monitor.feed(b"\x13\x37" + bytes(bad) + wire, t_s=10.0)
    assert monitor.counts["bad_crc"] + monitor.counts["bad_cobs"] >= 1 and monitor.latest == VECTOR
    assert monitor.fractions(10.05) == pytest.approx([0, 0.5, -1, 0, 0, 0, 0], abs=1e-4)
    assert not monitor.fractions(10.2).any()  # the firmware's watchdog: no frame for 100 ms, motors off
    assert "LED orange (actuated" in describe(VECTOR) and "1:+0.50" in describe(VECTOR)


def test_the_keyboard_arm_feels_a_force_as_resistance() -> None:
    force = np.zeros(7)
    arm = KeyboardArm(step_rad=0.1, resistance=lambda: force)
    arm.key("+")
    force[0] = -0.75  # the wall pushes back: a press into it moves a quarter step
    arm.key("+")
    force[0] = -1.0  # saturated: the joint does not move further in, but backs out freely
    arm.key("+")
    assert arm.angles[0] == pytest.approx(0.125)
    arm.key("-")
    assert arm.angles[0] == pytest.approx(0.025)


# -- the driver over a real pty ---------------------------------------------------------------------------------
LIGHTS = [("off", "dark", (60, 60, 60)), ("on", "green", (0, 200, 60)), ("actuated", "orange", (255, 140, 0)),
          ("fault", "red", (230, 30, 30))]


@pytest.fixture
def armed_link():
    """A driver on a pty, calibrated at zero, dead-man freshly pressed; 1 kHz downlink so no test waits a slot."""
    link = MasterArmLink()
    driver = link.driver(downlink_hz=1000.0, force_feedback=ForceFeedbackLaw(
        wall_width_deg=10.0, wall_stiffness_nm_per_rad=2.0, wall_damping_nms_per_rad=0.0, max_torque_nm=0.5))
    link.connect(driver)
    link.arm(driver)
    yield link, driver, DownlinkMonitor()
    driver.disconnect()
    link.close()


def sent(link: MasterArmLink, driver: MasterArmDriver, monitor: DownlinkMonitor, feedback: Feedback) -> DownlinkFrame:
    """Send ``feedback`` through the driver and return the frame the device end of the pty received."""
    time.sleep(0.0015)  # the next 1 kHz slot
    driver.send_feedback(feedback)
    frames = receive(link.port, monitor, 1)
    assert frames, "no downlink frame arrived"
    return frames[-1]


def test_the_led_follows_the_interface_light(armed_link) -> None:
    link, driver, monitor = armed_link
    seen = []
    for t, (state, colour, rgb) in enumerate(LIGHTS * 2):
        frame = sent(link, driver, monitor, Feedback(0.01 * t, LightState(state, colour, rgb),
                                                     LightState("active", "amber", (255, 191, 0))))
        seen.append((frame.interface_light, frame.rgb, frame.manipulator_light))
    assert seen == [(state, rgb, "active") for state, _, rgb in LIGHTS * 2]
    assert driver.feedback_state()["led_r"] == 230.0 and driver.counters()["downlink_frames"] == 8


def test_the_wall_torque_rises_toward_a_limit_and_vanishes_with_the_dead_man(armed_link) -> None:
    link, driver, monitor = armed_link
    elbow = 3  # joint 3 on encoder 3; the slave's limits are +-2 rad
    torques = []
    for angle in (1.5, 1.7, 1.85, 1.9, 1.95, 2.0, 2.1):
        pose = np.zeros(7)
        pose[elbow] = angle
        link.frame(driver, pose)
        frame = sent(link, driver, monitor, Feedback(angle, limit_distance_rad=(1.0,) * 7))
        assert frame.flag("force_feedback")
        torques.append(frame.forces[elbow] / FORCE_FULL_SCALE)
        assert [f for c, f in enumerate(frame.forces) if c != elbow] == [0] * 6
    assert torques[:2] == [0.0, 0.0]  # outside the last 10 degrees (1.825 rad)
    assert all(b < a for a, b in itertools.pairwise(torques[1:]))  # pushing back harder, nearer
    assert torques[-1] == pytest.approx(-1.0)  # saturated at the maximum torque past the limit
    assert driver.feedback_state()[f"torque_{elbow}_nm"] == pytest.approx(-0.5)
    link.frame(driver, pose, buttons=0)  # dead-man released: no force at all
    frame = sent(link, driver, monitor, Feedback(3.0))
    assert not frame.flag("force_feedback") and frame.forces == (0,) * 7


def test_an_estop_or_a_link_fault_sends_no_force(armed_link) -> None:
    link, driver, monitor = armed_link
    pose = np.zeros(7)
    pose[0] = 1.98
    link.frame(driver, pose)
    frame = sent(link, driver, monitor, Feedback(0.0, estop=True, fault=True))
    assert frame.flag("estop") and frame.flag("fault") and not frame.flag("force_feedback") and not any(frame.forces)
    time.sleep(driver.stale_after_s * 1.5)  # silence: the watchdog trips
    driver.poll(time.monotonic(), None)
    frame = sent(link, driver, monitor, Feedback(1.0))
    assert not frame.flag("force_feedback") and not any(frame.forces)


def test_contact_is_felt_through_the_jacobian_transpose(armed_link) -> None:
    link, driver, monitor = armed_link
    link.frame(driver, np.zeros(7))
    jac = np.zeros((6, 7))
    jac[2, 1] = -1.0  # joint 1 lifts the tool (z); joint 1 is on encoder 1
    wrench = (0.0, 0.0, 200.0, 0.0, 0.0, 0.0)  # the environment pushes the tool up [N]
    feedback = Feedback(0.0, in_contact=True, contact_wrench_world=wrench, tool_jacobian=tuple(map(tuple, jac)))
    frame = sent(link, driver, monitor, feedback)
    expected = -200.0 * driver.force_feedback.contact_scale / driver.force_feedback.max_torque_nm
    assert frame.flag("contact") and frame.forces[1] / FORCE_FULL_SCALE == pytest.approx(expected, abs=1e-4)


def test_disconnect_sends_the_lights_dark_and_no_force(armed_link) -> None:
    link, driver, monitor = armed_link
    sent(link, driver, monitor, Feedback(0.0, LightState("actuated", "orange", (255, 140, 0))))
    driver.disconnect()
    frame = receive(link.port, monitor, 1)[-1]
    assert frame.interface_light == "off" and frame.flags == 0 and not any(frame.forces)


def test_the_emulator_prints_the_downlink_it_receives() -> None:
    cmd = [sys.executable, "-m", "drivers.master_arm.emulator", "--duration", "1.5", "--hold", "5", "--noise", "0"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, text=True)
    try:
        port = proc.stdout.readline().split("--master-port ")[1].strip()
        driver = MasterArmDriver(("a", "b"), -np.ones(2), np.ones(2), np.zeros(2), port=port)
        driver.connect()
        driver.send_feedback(Feedback(0.0, LightState("actuated", "orange", (255, 140, 0)), in_contact=True))
        driver.disconnect()
        out = proc.communicate(timeout=10)[0]
    finally:
        proc.kill()
        proc.wait(timeout=10)
    assert "downlink: LED orange (actuated, #ff8c00)" in out and "flags contact" in out
    assert "downlink: LED dark (off" in out  # the disconnect's frame


@settings(max_examples=300, deadline=None, derandomize=True, database=None)
@given(st.binary(max_size=40), st.integers(0, 25), st.integers(0, 255))
def test_the_device_side_survives_any_bytes(garbage: bytes, offset: int, value: int) -> None:
    monitor = DownlinkMonitor()
    wire = bytearray(encode_downlink(VECTOR))
    changed = wire[1 + offset] != (value or 1)
    wire[1 + offset] = value or 1  # one byte inside the COBS block, maybe changed (never to the delimiter)
    frames = monitor.feed(garbage + bytes(wire) + garbage)  # only FrameError may be raised inside, and is counted
    assert frames == ([] if changed else [VECTOR])  # a CRC-16 catches every single-byte error

"""Phone driver over real UDP on 127.0.0.1: the seed's formulas and the unit variant, buttons, pairing, HMAC
and replay protection, input validation, watchdog, the two apps' formats and the emulator."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time

import numpy as np
import pytest

from app.core.errors import DriverError, UnknownNameError
from drivers.base import DriverContext, HealthState
from drivers.phone import PLUGIN, PhoneConfig
from drivers.phone.driver import PhoneDriver
from drivers.phone.emulator import PhonePose, datagrams
from drivers.phone.mapping import PhoneMapper, seed_direction, unit_direction
from drivers.phone.orientation import (
    gravity_from_orientation,
    matrix_from_orientation,
    matrix_from_quaternion,
    orientation_from_matrix,
    quaternion_from_matrix,
)
from drivers.phone.packets import PhoneButtons, encode_project, sign
from tests.conftest import ROOT
from tests.device_rigs import UdpSender

KEY = b"correct horse battery staple"
RELEASED = PhoneButtons()
HOLD = PhoneButtons(actuate=True)
FORWARD = PhoneButtons(actuate=True, forward=True)


@pytest.fixture
def phone():
    driver = PhoneDriver("127.0.0.1", 0)
    driver.connect()
    sender = UdpSender(driver)
    yield driver, sender
    sender.close()
    driver.disconnect()


class Phone:
    """Builds project packets with a rising sequence number."""

    def __init__(self, key: bytes | None = None) -> None:
        self.seq, self.key = 100, key

    def packet(self, azimuth: float = 0.0, pitch: float = 0.0, roll: float = 0.0,
               buttons: PhoneButtons = RELEASED) -> bytes:
        self.seq += 1
        return datagrams(PhonePose(azimuth, pitch, roll, buttons), "project", self.seq, 1.0, self.key)[0]


# -- the formulas -----------------------------------------------------------------------------------------------
ELEVATIONS = [0.0, math.radians(30), math.radians(45), math.radians(90), -math.radians(45)]


@pytest.mark.parametrize("elevation", ELEVATIONS)
@pytest.mark.parametrize("heading", [0.0, math.radians(90), math.radians(-60)])
def test_seed_formulas_as_written(elevation: float, heading: float) -> None:
    gravity = tuple(gravity_from_orientation(0.0, -elevation, 0.0))  # top edge raised by `elevation`
    r = math.sin(elevation)  # g_y / g
    expected = [(1 - r) * math.sin(heading), (1 - r) * math.cos(heading), r]
    np.testing.assert_allclose(seed_direction(gravity, heading), expected, atol=1e-9)


@pytest.mark.parametrize("elevation", ELEVATIONS)
@pytest.mark.parametrize("heading", [0.0, math.radians(90), math.radians(-60)])
def test_unit_mapping_points_exactly_along_the_device(elevation: float, heading: float) -> None:
    gravity = tuple(gravity_from_orientation(0.0, -elevation, 0.0))
    d = unit_direction(gravity, heading)
    r = matrix_from_orientation(heading, -elevation, 0.0)  # device y axis in world axes, heading from +y
    np.testing.assert_allclose(d, r[:, 1], atol=1e-9)
    assert np.linalg.norm(d) == pytest.approx(1.0)


def test_the_seed_direction_is_not_a_unit_vector_at_45_degrees() -> None:
    gravity = tuple(gravity_from_orientation(0.0, -math.radians(45), 0.0))
    seed, unit = seed_direction(gravity, 0.0), unit_direction(gravity, 0.0)
    assert math.degrees(math.atan2(seed[2], seed[1])) == pytest.approx(67.5, abs=0.01)
    assert np.linalg.norm(seed) == pytest.approx(0.765, abs=1e-3)
    np.testing.assert_allclose(unit, [0.0, math.sqrt(0.5), math.sqrt(0.5)], atol=1e-9)


@pytest.mark.parametrize("apr", [(0.3, -0.4, 0.2), (-2.5, 0.9, -1.2), (1.0, 0.0, 3.0)])
def test_orientation_conversions_round_trip(apr: tuple[float, float, float]) -> None:
    r = matrix_from_orientation(*apr)
    np.testing.assert_allclose(matrix_from_quaternion(*quaternion_from_matrix(r)), r, atol=1e-12)
    np.testing.assert_allclose(orientation_from_matrix(r), apr, atol=1e-12)


@pytest.mark.parametrize(("mapping", "expected"), [("seed", [-0.2, 0.0, 0.0]), ("unit", [0.0, 0.2, 0.0])])
def test_orientation_axes_follow_the_phone_heading_only_in_the_unit_mapping(mapping: str, expected: list) -> None:
    mapper = PhoneMapper(mapping, orientation_gain=2.0)
    g = (0.0, 0.0, 9.81)
    held = PhoneButtons(actuate=True, orientation=True)
    mapper.twist(g, (0.0, 0.0, 0.0), PhoneButtons())  # az0 = 0: the manipulator's +y
    mapper.twist(g, (math.pi / 2, 0.0, 0.0), held)  # pressed while facing the manipulator's +x
    w = mapper.twist(g, (math.pi / 2, 0.1, 0.0), held)[3:]  # top edge tipped down by 0.1 rad
    np.testing.assert_allclose(w, expected, atol=1e-12)  # unit: a tip toward +x is a rotation about +y


def test_unknown_mapping_lists_the_choices() -> None:
    with pytest.raises(UnknownNameError, match="seed, unit"):
        PhoneMapper("tilt")


# -- over UDP ---------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("mapping", "expected"), [("seed", [0.5, 0.0, 0.5]), ("unit", [math.sqrt(0.75), 0.0, 0.5])])
def test_forward_arrow_moves_along_the_line_the_phone_points_at(mapping: str, expected: list[float]) -> None:
    driver = PhoneDriver("127.0.0.1", 0, mapping=mapping)
    driver.connect()
    sender, phone = UdpSender(driver), Phone()
    sender.send(phone.packet(azimuth=0.4))  # az0: the manipulator's +y
    cmd = sender.send(phone.packet(azimuth=0.4 + math.pi / 2, pitch=-math.radians(30), buttons=FORWARD))
    assert cmd.enable and cmd.frame.value == "base"
    np.testing.assert_allclose(cmd.twist[:3], expected, atol=1e-4)
    np.testing.assert_allclose(cmd.twist[3:], 0.0)
    backward = sender.send(phone.packet(azimuth=0.4 + math.pi / 2, pitch=-math.radians(30),
                                        buttons=PhoneButtons(actuate=True, backward=True)))
    np.testing.assert_allclose(backward.twist[:3], -np.array(expected), atol=1e-4)
    both = sender.send(phone.packet(buttons=PhoneButtons(actuate=True, forward=True, backward=True)))
    np.testing.assert_allclose(both.twist, 0.0)
    sender.close()
    driver.disconnect()


def test_orientation_button_commands_the_change_since_the_press(phone) -> None:
    driver, sender = phone
    p = Phone()
    sender.send(p.packet(roll=0.1))
    pressed = PhoneButtons(actuate=True, orientation=True)
    assert np.allclose(sender.send(p.packet(roll=0.1, buttons=pressed)).twist, 0.0)
    cmd = sender.send(p.packet(roll=0.3, pitch=-0.1, azimuth=0.05, buttons=pressed))
    gain = driver.mapper.orientation_gain
    np.testing.assert_allclose(cmd.twist[3:], gain * np.array([0.1, 0.2, -0.05]), atol=1e-4)
    np.testing.assert_allclose(cmd.twist[:3], 0.0)
    assert np.allclose(sender.send(p.packet(roll=0.3, buttons=HOLD)).twist, 0.0)  # released
    assert np.allclose(sender.send(p.packet(roll=0.3, buttons=pressed)).twist, 0.0)  # new reference


def test_no_dead_man_no_motion_and_tool_button(phone) -> None:
    _, sender = phone
    p = Phone()
    cmd = sender.send(p.packet(buttons=PhoneButtons(forward=True, tool=True)))
    assert not cmd.enable and cmd.gripper.value == "hold"
    cmd = sender.send(p.packet(buttons=PhoneButtons(forward=True, tool=True, actuate=True)))
    assert cmd.enable and cmd.gripper.value == "open"
    assert sender.send(p.packet(buttons=HOLD)).gripper.value == "close"


def test_pairing_ignores_every_other_sender(phone) -> None:
    driver, first = phone
    second = UdpSender(driver)
    p = Phone()
    second.send(b"not a packet")  # an invalid packet does not pair
    assert driver.peer is None
    first.send(p.packet(buttons=HOLD))
    assert driver.peer == first.sock.getsockname()
    cmd = second.send(p.packet(buttons=FORWARD))  # valid, but from the wrong address
    assert not np.any(cmd.twist)
    assert driver.counters()["foreign_sender"] == 1
    assert driver.counters()["accepted"] == 1
    second.close()


def test_pair_key_demands_a_valid_hmac_and_a_rising_sequence() -> None:
    driver = PhoneDriver("127.0.0.1", 0, pair_key=KEY)
    driver.connect()
    sender, signed, unsigned = UdpSender(driver), Phone(KEY), Phone()
    sender.send(unsigned.packet(buttons=FORWARD))
    sender.send(Phone(b"the wrong key!").packet(buttons=FORWARD))
    sender.send(b"1.00000, 3,   0.000,  0.000,  9.807, 83,   0.000,  0.000,  9.807")  # Sensorstream: unsigned
    assert driver.counters()["bad_hmac"] == 3 and "accepted" not in driver.counters()
    first = signed.packet(buttons=HOLD)
    assert sender.send(first).enable
    cmd = sender.send(signed.packet(buttons=FORWARD))
    assert cmd.twist[1] == pytest.approx(1.0, abs=1e-4)
    replay = sender.send(first)  # dropped: the command is still the forward packet's
    assert replay.twist[1] == pytest.approx(1.0, abs=1e-4) and driver.counters()["replayed"] == 1
    signed.seq -= 5
    sender.send(signed.packet(buttons=HOLD))  # a lower sequence number, correctly signed
    assert driver.counters()["replayed"] == 2
    assert driver.counters()["accepted"] == 2
    sender.close()
    driver.disconnect()


def _project(**changes: object) -> bytes:
    doc = json.loads(encode_project(7, 1.0, (0.0, 0.0, 9.81), (0.0, 0.0, 0.0, 1.0), FORWARD))
    doc.update(changes)
    return json.dumps({k: v for k, v in doc.items() if v is not None}).encode()


@pytest.mark.parametrize(("data", "counter"), [
    (b"x" * 3000, "oversize"),
    (b"\xff\xfe{}", "not_utf8"),
    (b"{not json", "malformed"),
    (b'{"version": 1, "seq": NaN}', "non_finite"),
    (_project(gravity_mps2=[0.0, 0.0, 1e999]), "non_finite"),
    (_project(gravity_mps2=[0.0, 0.0, 0.5]), "out_of_range"),
    (_project(rotation_vector=[0.9, 0.9, 0.9]), "out_of_range"),
    (_project(orientation_rad={"azimuth": 9.0, "pitch": 0.0, "roll": 0.0}, rotation_vector=None), "out_of_range"),
    (_project(orientation_rad={"azimuth": 0.0, "pitch": 0.0, "roll": 0.0}), "schema"),
    (b'{"a":' + b"[" * 1020 + b"]" * 1020 + b"}", "malformed"),
    (_project(seq=-1), "schema"),
    (_project(buttons={"actuate": 1}), "schema"),
    (_project(extra=True), "schema"),
    (b"[" * 1500 + b"]" * 1500, "oversize"),
    (b"[" * 1000 + b"]" * 1000, "malformed"),
    (b'{"type": "android.sensor.light", "timestamp": 1, "values": [3.0]}', "ignored_sensor"),
    (b"1.0, 99, 1, 2, 3", "malformed"),
])
def test_bad_packets_are_counted_and_cause_no_motion(phone, data: bytes, counter: str) -> None:
    driver, sender = phone
    cmd = sender.send(data)
    assert cmd is None
    assert driver.counters()[counter] == 1
    assert driver.peer is None


def test_watchdog_stops_motion_after_silence(phone) -> None:
    driver, sender = phone
    assert sender.send(Phone().packet(buttons=FORWARD)).enable
    assert driver.health.state is HealthState.OK
    time.sleep(driver.stale_after_s + 0.05)
    cmd = driver.poll(time.monotonic(), None)
    assert not cmd.enable and not np.any(cmd.twist)
    assert driver.health.state is HealthState.STALE
    assert driver.counters()["watchdog_trips"] == 1


def test_command_timestamp_is_when_the_reading_arrived(phone) -> None:
    driver, sender = phone
    sender.send(Phone().packet(buttons=HOLD))
    time.sleep(0.05)
    now = time.monotonic()
    cmd = driver.poll(now, None)
    assert 0.04 < now - cmd.timestamp_s < driver.stale_after_s


def test_bind_failure_says_what_to_do(phone) -> None:
    driver, _ = phone
    other = PhoneDriver("127.0.0.1", driver.address[1])
    with pytest.raises(DriverError, match="--phone-port"):
        other.connect()


def test_plugin_reads_its_flags() -> None:
    config = PhoneConfig(bind="127.0.0.1", port=0, pair_key="a long secret", mapping="seed")
    driver = PLUGIN.make(DriverContext(("a",), -np.ones(1), np.ones(1), np.zeros(1), config=config))
    assert (driver.bind, driver.port, driver.pair_key, driver.mapper.mapping) == (
        "127.0.0.1", 0, b"a long secret", "seed")
    with pytest.raises(DriverError, match="pair-key"):
        PhoneDriver(pair_key=b"short")


def test_signatures_cover_the_body() -> None:
    body = b'{"a": 1}'
    assert sign(body, KEY).startswith(body + b"\n") and len(sign(body, KEY)) == len(body) + 65


@pytest.mark.parametrize("fmt", ["project", "sensorstream"])
def test_emulator_command_line_drives_the_driver(fmt: str) -> None:
    driver = PhoneDriver("127.0.0.1", 0, pair_key=KEY if fmt == "project" else None)
    driver.connect()
    cmd = [sys.executable, "-m", "drivers.phone.emulator", "--to", f"127.0.0.1:{driver.address[1]}",
           "--format", fmt, "--duration", "1.2", "--rate", "100"] + (["--pair-key", KEY.decode()] if fmt == "project"
                                                                       else [])
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, text=True)
    try:
        deadline, moving = time.monotonic() + 5.0, False
        while time.monotonic() < deadline and proc.poll() is None:
            cmd_ = driver.poll(time.monotonic(), None)
            moving = moving or bool(cmd_ is not None and cmd_.enable and cmd_.twist[1] > 0.5)
            time.sleep(0.01)
    finally:
        proc.wait(timeout=10)
    assert proc.returncode == 0
    counts = driver.counters()
    assert counts["accepted"] > 50 and counts["accepted"] == counts["received"]
    assert moving == (fmt == "project")  # the app formats carry no dead-man
    driver.disconnect()

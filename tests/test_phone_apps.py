"""The two Android apps' real bytes: SensaGram's JSON and Sensorstream IMU+GPS v1 and v2 lines, reproduced from
their source's format strings, fed through UDP on 127.0.0.1 for each sensor set, and the command they give."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from drivers.phone.app_streams import AppStream
from drivers.phone.apps import decode_datagram
from drivers.phone.driver import PhoneDriver
from drivers.phone.javafmt import float_to_string, format_fixed
from drivers.phone.orientation import (
    legacy_orientation_from_matrix,
    matrix_from_orientation,
    quaternion_from_matrix,
)
from drivers.phone.packets import PacketRejected, encode_project
from drivers.phone.scripts import PhonePose
from drivers.phone.sensagram import encode_event, encode_location
from drivers.phone.sensorstream_encode import GpsFix, StreamReading, encode_sensorstream
from tests.device_rigs import UdpSender

# robbeofficial/android_sensor_bridge, scripts/sensorstreamgps_bridge.py line 40: a 2017 Sensorstream datagram
# split at commas, after its timestamp and its first id (" 1").
REAL_2017_FIELDS = ['  52.517632', '  13.447430', '  83.2', ' 3', '   5.801', '-13.746', '-28.710', ' 4', '  11.797',
                    '  0.481', ' -3.857', ' 6', '  3782828.967', '  904506.791', ' 5038124.782', ' 7', ' -0.253',
                    '-0.131', ' 0.212', ' 8', ' 1496608842000', ' 86', ' 32']


@pytest.fixture
def phone():
    driver = PhoneDriver("127.0.0.1", 0)
    driver.connect()
    sender = UdpSender(driver)
    yield driver, sender
    sender.close()
    driver.disconnect()


def rejection(data: bytes) -> PacketRejected:
    with pytest.raises(PacketRejected) as caught:
        decode_datagram(data, None)
    return caught.value


# -- Java's number text ---------------------------------------------------------------------------------------
@pytest.mark.parametrize(("value", "text"), [(0.0, "0.0"), (-0.0, "-0.0"), (9.80665, "9.80665"), (1.2e-4, "1.2E-4"),
                                             (1e7, "1.0E7"), (100.0, "100.0"), (0.3, "0.3"), (1.4e-45, "1.4E-45")])
def test_float_to_string_is_javas(value: float, text: str) -> None:
    assert float_to_string(value) == text


@pytest.mark.parametrize(("value", "decimals", "width", "text"), [
    (float(np.float32(5.801)), 3, 7, "  5.801"), (-13.746, 3, 7, "-13.746"), (-1e-4, 3, 0, "-0.000"),
    (0.15, 1, 0, "0.2"),  # half-up on the shortest digits, not on the binary value 0.1499...
    (2.5, 0, 0, "3"), (52.517632, 6, 10, " 52.517632")])
def test_format_fixed_is_javas_string_format(value: float, decimals: int, width: int, text: str) -> None:
    assert format_fixed(value, decimals, width) == text


# -- the apps' bytes ------------------------------------------------------------------------------------------
def test_sensagram_event_bytes() -> None:
    # SensorStreamer.onSensorChanged: map order timestamp, values, type; Jackson writes it without spaces
    assert encode_event("android.sensor.gravity", 3925657519043709, (0.0, -0.5, 9.80665)) == (
        b'{"timestamp":3925657519043709,"values":[0.0,-0.5,9.80665],"type":"android.sensor.gravity"}')
    assert encode_event("android.sensor.rotation_vector", 1, (1.2e-4, 0.0, 0.38268343, 0.9238795, 0.2617994)) == (
        b'{"timestamp":1,"values":[1.2E-4,0.0,0.38268343,0.9238795,0.2617994],"type":"android.sensor.rotation_vector"}')


def test_sensagram_gps_bytes_and_fields_by_api_level() -> None:
    old = encode_location(153.0, -27.5, 30.0, 1718000000000, 5, api_level=21)
    assert old == (b'{"type":"android.gps","longitude":153.0,"latitude":-27.5,"altitude":30.0,"bearing":0.0,'
                   b'"accuracy":5.0,"speed":0.0,"time":1718000000000}')
    keys = list(json.loads(encode_location(153.0, -27.5, 30.0, 1718000000000, 5, api_level=34)))
    assert keys[8:] == ["speedAccuracyMetersPerSecond", "bearingAccuracyDegrees", "elapsedRealtimeNanos",
                        "verticalAccuracyMeters", "elapsedRealtimeAgeMillis", "elapsedRealtimeUncertaintyNanos"]
    assert rejection(old).counter == "ignored_sensor"


def test_sensorstream_v1_reproduces_the_real_2017_datagram() -> None:
    gps = GpsFix(52.517632, 13.447430, 83.2, (3782828.967, 904506.791, 5038124.782), (-0.253, -0.131, 0.212),
                 1496608842000)
    reading = StreamReading(12345678901234, (5.801, -13.746, -28.710), gyroscope=(11.797, 0.481, -3.857), gps=gps,
                            battery_temp_c=32)
    line = encode_sensorstream(reading, "v1").decode()
    stamp, first_id, *fields = line.split(",")
    assert (first_id, fields) == (" 1", REAL_2017_FIELDS)
    assert stamp == "12345.67855"  # ns * (1.0f / 1e9f), a float: not 12345.67890
    assert rejection(line.encode()).counter == "ignored_sensor"  # no gravity or orientation ticked


def test_sensorstream_v2_bytes() -> None:
    reading = StreamReading(1_000_000_000_000, (0.0, 0.0, 9.80665), gravity=(0.0, 0.0, 9.80665),
                            rotation_vector=(0.0, 0.0, 0.7071068), pressure_hpa=1013.25, battery_temp_c=31)
    assert encode_sensorstream(reading, "v2") == (
        b"999.99997, 3, 0.000,0.000,9.807, 83, 0.000,0.000,9.807, 84, 0.000,0.000,0.707, "
        b"85,-0.000,-1.000,0.000,1.000,-0.000,0.000,0.000,0.000,1.000, 86,0.707,0.000,0.000,0.707, "
        b"87, 1013.250, 88, 31")
    # -0.000: in floats 0.7071068f is 0.70710683, so 1 - 2 z^2 is -1.2e-7, and Java keeps the sign
    assert encode_sensorstream(reading, "v1") == (
        b"999.99997, 3,   0.000,  0.000,  9.807, 83,   0.000,  0.000,  9.807, 84,   0.000,  0.000,  0.707, "
        b"85, 1013.250, 86, 31")


# -- parsing --------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("layout", ["v1", "v2"])
def test_both_layouts_parse_with_pressure_and_battery(layout: str) -> None:
    reading = StreamReading(10**12, (0.0, 6.93, 6.93), gravity=(0.0, 6.93, 6.93), rotation_vector=(0.3827, 0.0, 0.0),
                            pressure_hpa=1013.25, battery_temp_c=31)
    sample = decode_datagram(encode_sensorstream(reading, layout), None)
    assert sample.gravity_mps2 == (0.0, 6.93, 6.93)
    assert sample.orientation_rad[1] == pytest.approx(-math.radians(45), abs=1e-3)


def test_legacy_orientation_follows_aosp() -> None:
    # OrientationSensor::process on quatToMatrix(q): azimuth atan2(-R[1][0], R[0][0]), pitch atan2(-R[2][1], R[2][2]),
    # roll asin(R[2][0]), with R[0][1] = 2(xy - wz), R[1][0] = 2(xy + wz), R[2][0] = 2(xz - wy), R[2][1] = 2(yz + wx)
    for apr in [(0.3, -0.4, 0.2), (2.0, 0.7, -0.9), (-1.0, -1.2, 0.5)]:
        x, y, z, w = quaternion_from_matrix(matrix_from_orientation(*apr))
        expected = (math.atan2(-2 * (x * y + w * z), 1 - 2 * (y * y + z * z)) % (2 * math.pi),
                    math.atan2(-2 * (y * z + w * x), 1 - 2 * (x * x + y * y)), math.asin(2 * (x * z - w * y)))
        np.testing.assert_allclose(legacy_orientation_from_matrix(matrix_from_orientation(*apr)), expected, atol=1e-12)


@pytest.mark.parametrize("layout", ["v1", "v2"])
def test_orientation_81_and_rotation_vector_84_agree(layout: str) -> None:
    apr = (0.8, -0.5, 0.6)  # tilted and rolled: where the legacy angles differ most from getOrientation's
    r = matrix_from_orientation(*apr)
    legacy = tuple(math.degrees(a) for a in legacy_orientation_from_matrix(r))
    via_81 = decode_datagram(encode_sensorstream(StreamReading(1, (0.0, 0.0, 9.8), orientation_deg=legacy), layout),
                             None)
    via_84 = decode_datagram(encode_sensorstream(
        StreamReading(1, (0.0, 0.0, 9.8), rotation_vector=quaternion_from_matrix(r)[:3]), layout), None)
    np.testing.assert_allclose(via_81.orientation_rad, apr, atol=1e-4)
    np.testing.assert_allclose(via_84.orientation_rad, apr, atol=3e-3)  # x, y, z rounded to 3 decimals


def test_rotation_vector_rounding_near_180_degrees_is_accepted() -> None:
    sample = decode_datagram(b"1.00000, 3,   0.000,  0.000,  9.807, 84,   0.577,  0.578,  0.578", None)  # |xyz| 1.0005
    assert sample.orientation_rad is not None
    error = rejection(b"1.00000, 3,   0.000,  0.000,  9.807, 84,   0.600,  0.600,  0.600")
    assert error.counter == "out_of_range" and "1.0392 exceeds 1" in str(error)


@pytest.mark.parametrize("data", [
    b"1.0, 3, 0.0, 0.0, 9.8, 99, 1.0",  # unknown id
    b"1.0, 3, 0.0, 0.0, 9.8, 83, 0.0, 0.0",  # truncated
    b"1.0, 83, 0.0, 0.0, 9.8, 83, 0.0, 0.0, 9.8",  # repeated
    b"1.0, 85, 1013.2, 87, 3.0",  # v1's pressure then v2's pressure
])
def test_lines_that_fit_no_layout_are_malformed(data: bytes) -> None:
    assert rejection(data).counter == "malformed"


@pytest.mark.parametrize("data", [
    encode_project(1, 1.0, (0.0, 0.0, 9.8), (1.4e154, 0.0, 0.0, 1.0), PhonePose().buttons),
    b'{"timestamp":1,"values":[1e200,0.0,0.0],"type":"android.sensor.rotation_vector"}',
    b"1.0, 3, 0.0, 0.0, 9.8, 84, 1e200, 0.0, 0.0",
    b'{"timestamp":1000000000000000000000000000000,"values":[0.0,0.0,9.8],"type":"android.sensor.gravity"}',
])
def test_huge_numbers_are_rejected_not_raised(phone, data: bytes) -> None:
    driver, sender = phone
    assert sender.send(data) is None
    assert driver.counters().get("out_of_range", 0) + driver.counters().get("schema", 0) == 1


# -- through the driver, for each app and sensor set ------------------------------------------------------------
SETS = [("sensagram", ("gravity", "rotation_vector")),
        ("sensagram", ("accelerometer", "gravity", "rotation_vector", "gps")),
        ("sensorstream", ("gravity", "rotation_vector")), ("sensorstream", ("gravity", "orientation")),
        ("sensorstream", ("orientation", "linear_acceleration", "gravity", "rotation_vector", "pressure", "battery",
                          "gps")),
        ("sensorstream-v2", ("gravity", "rotation_vector")), ("sensorstream-v2", ("gravity", "orientation")),
        ("sensorstream-v2", ("orientation", "linear_acceleration", "gravity", "rotation_vector", "pressure",
                             "battery", "gps"))]


@pytest.mark.parametrize(("fmt", "sensors"), SETS)
def test_app_stream_with_console_keys_moves_along_the_phone(phone, fmt: str, sensors: tuple[str, ...]) -> None:
    driver, sender = phone
    app = AppStream(fmt, sensors)
    for packet in app.datagrams(PhonePose(azimuth=0.4), 0.0):  # az0: the manipulator's +y
        sender.send(packet)
    driver.on_console_keys(frozenset())
    driver.on_console_keys(frozenset({"space", "up"}))
    for packet in app.datagrams(PhonePose(azimuth=0.4 + math.pi / 2, pitch=-math.radians(30)), 0.02):
        cmd = sender.send(packet)
    assert cmd.enable and cmd.gripper.value == "close"
    np.testing.assert_allclose(cmd.twist[:3], [math.sqrt(0.75), 0.0, 0.5], atol=3e-3)
    counts = driver.counters()
    assert counts["accepted"] + counts.get("ignored_sensor", 0) == counts["received"]
    assert counts.get("ignored_sensor", 0) == (sensors.count("accelerometer") * 2 + sensors.count("gps")
                                               if fmt == "sensagram" else 0)


@pytest.mark.parametrize("fmt", ["sensorstream", "sensorstream-v2"])
def test_orientation_mode_turns_the_same_way_via_81_and_84(fmt: str) -> None:
    turns = []
    for sensors in (("gravity", "orientation"), ("gravity", "rotation_vector")):
        driver = PhoneDriver("127.0.0.1", 0)
        driver.connect()
        sender, app = UdpSender(driver), AppStream(fmt, sensors)
        for packet in app.datagrams(PhonePose(pitch=-0.3), 0.0):
            sender.send(packet)
        driver.on_console_keys(frozenset())
        driver.on_console_keys(frozenset({"space", "o"}))
        driver.poll(0.0, None)  # the Orientation press: its reference pose
        for packet in app.datagrams(PhonePose(pitch=-0.3, roll=0.35), 0.02):
            cmd = sender.send(packet)
        turns.append(cmd.twist[3:])
        sender.close()
        driver.disconnect()
    np.testing.assert_allclose(turns[0], turns[1], atol=1e-2)
    assert turns[0][1] == pytest.approx(2.0 * 0.35, abs=1e-2)  # a roll to the right turns the tool about +y


def test_a_set_without_gravity_says_what_to_tick(phone) -> None:
    driver, sender = phone
    assert sender.send(AppStream("sensorstream", ("rotation_vector",)).datagrams(PhonePose(), 0.0)[0]) is not None
    assert "never sent gravity" in driver.health.message

"""Sensorstream IMU+GPS lines exactly as the app writes them (layouts in :mod:`drivers.phone.sensorstream`).

Followed line by line (``PreferencesActivity.java`` of each source; see ``docs/drivers/phone.md``):
the GPS position block is inserted before the accelerometer, then the timestamp ``"%.5f"`` of
``event.timestamp * NS2S`` with ``NS2S = 1.0f / 1e9f`` (a float, so not exactly 1e-9) before everything.
v1 writes three-value sensors as ``", %d, %7.3f,%7.3f,%7.3f"``; v2 as ``", %d, %.3f,%.3f,%.3f"`` and adds
the rotation matrix and quaternion that ``SensorManager`` derives from the three rotation-vector values in
32-bit floats. Sensor values are Android ``float`` s (rounded here to 32 bits); GPS values are doubles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drivers.phone.javafmt import format_fixed
from drivers.phone.sensorstream import LAYOUTS

NS2S = float(np.float32(1.0) / np.float32(1e9))  # the app's "1.0f / 1000000000.0f" [s/ns]
Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class GpsFix:
    """A GPS fix as the app streams it: latitude, longitude [deg], height [m]; ECEF [m]; velocity [m/s]."""

    latitude_deg: float
    longitude_deg: float
    height_m: float
    ecef_m: Vec3
    velocity_mps: Vec3
    utc_ms: int


@dataclass(frozen=True)
class StreamReading:
    """What one Sensorstream line carries (None: not ticked, or not fresh within the app's 0.5 s)."""

    timestamp_ns: int
    accelerometer: Vec3
    gyroscope: Vec3 | None = None
    magnetometer: Vec3 | None = None
    gps: GpsFix | None = None
    orientation_deg: Vec3 | None = None
    linear_acceleration: Vec3 | None = None
    gravity: Vec3 | None = None
    rotation_vector: Vec3 | None = None
    pressure_hpa: float | None = None
    battery_temp_c: int | None = None


def _f32(v: float) -> float:
    return float(np.float32(v))


def _block(layout: str, sensor_id: int, values: tuple[float, ...]) -> str:
    width = 7 if layout == "v1" else 0
    return f", {sensor_id}, " + ",".join(format_fixed(_f32(v), 3, width) for v in values)


def android_matrix_and_quaternion(rv: Vec3) -> tuple[list[np.float32], list[np.float32]]:
    """``SensorManager.getRotationMatrixFromVector`` (9) and ``getQuaternionFromVector`` (w, x, y, z) of a
    three-value rotation vector, in the same float arithmetic."""
    q1, q2, q3 = (np.float32(v) for v in rv)
    q0 = np.float32(1) - q1 * q1 - q2 * q2 - q3 * q3
    q0 = np.float32(math.sqrt(float(q0))) if q0 > 0 else np.float32(0)
    two = np.float32(2)
    sq1, sq2, sq3 = two * q1 * q1, two * q2 * q2, two * q3 * q3
    q1q2, q3q0, q1q3 = two * q1 * q2, two * q3 * q0, two * q1 * q3
    q2q0, q2q3, q1q0 = two * q2 * q0, two * q2 * q3, two * q1 * q0
    one = np.float32(1)
    matrix = [one - sq2 - sq3, q1q2 - q3q0, q1q3 + q2q0,
              q1q2 + q3q0, one - sq1 - sq3, q2q3 - q1q0,
              q1q3 - q2q0, q2q3 + q1q0, one - sq1 - sq2]
    return matrix, [q0, q1, q2, q3]


def encode_sensorstream(r: StreamReading, layout: str = "v1") -> bytes:
    """The line the app sends for ``r`` in ``layout`` ("v1" or "v2")."""
    if layout not in LAYOUTS:
        raise ValueError(f"Sensorstream layout must be one of {sorted(LAYOUTS)}, got {layout!r}")
    out = _block(layout, 3, r.accelerometer)
    for sensor_id, values in ((4, r.gyroscope), (5, r.magnetometer)):
        if values is not None:
            out += _block(layout, sensor_id, values)
    if r.gps is not None:
        g = r.gps
        out = (f", 1, {format_fixed(g.latitude_deg, 6, 10)},{format_fixed(g.longitude_deg, 6, 11)},"
               f"{format_fixed(g.height_m, 1, 6)}" + out)
        out += ", 6, " + ",".join(format_fixed(v, 3, 12) for v in g.ecef_m)
        out += ", 7, " + ",".join(format_fixed(v, 3, 6) for v in g.velocity_mps)
        out += f", 8, {int(g.utc_ms)}"
    for sensor_id, values in ((81, r.orientation_deg), (82, r.linear_acceleration), (83, r.gravity)):
        if values is not None:
            out += _block(layout, sensor_id, values)
    if r.rotation_vector is not None:
        out += _block(layout, 84, r.rotation_vector)
        if layout == "v2":
            matrix, quaternion = android_matrix_and_quaternion(r.rotation_vector)
            out += ", 85," + ",".join(format_fixed(float(v), 3) for v in matrix)
            out += ", 86," + ",".join(format_fixed(float(v), 3) for v in quaternion)
    pressure_id, battery_id = (85, 86) if layout == "v1" else (87, 88)
    if r.pressure_hpa is not None:
        out += _block(layout, pressure_id, (r.pressure_hpa,))
    if r.battery_temp_c is not None:
        out += f", {battery_id}, {int(r.battery_temp_c)}"
    return (format_fixed(r.timestamp_ns * NS2S, 5) + out).encode()

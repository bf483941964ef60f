"""Sensorstream IMU+GPS (de.lorenz_fenster.sensorstreamgps): one CSV line per accelerometer event.

``TIMESTAMP, ID, v, v, v, ID, v, ...``: the accelerometer (3) always, the gyroscope (4) and magnetometer (5)
when they reported within 0.5 s, then the sensors ticked in the app. Two published layouts share ids 1-84:

========  =====================================  ============================================
id        v1 (SourceForge source, the 2017 data)  v2 (the author's 2014 "V2.0" source)
========  =====================================  ============================================
1, 6, 7   GPS: lat/lon/height, ECEF xyz, velocity (3 values each); 8: GPS UTC time [ms] (1)
3, 4, 5   accelerometer [m/s^2], gyroscope [rad/s], magnetometer [uT] (3)
81        legacy orientation sensor: azimuth, pitch, roll [deg] (3)
82, 83    linear acceleration, gravity [m/s^2] (3)
84        rotation vector x, y, z (3)
85        pressure [hPa] (1)                      rotation matrix from 84 (9)
86        battery temperature [deg C] (1)          quaternion w, x, y, z from 84 (4)
87, 88    -                                       pressure (1), battery temperature (1)
========  =====================================  ============================================

Which layout a store build sends is not known, so :func:`parse_sensorstream` accepts a line whose ids and
value counts fit either (and rejects the rare line that fits both with different readings).
Encoding lives in :mod:`drivers.phone.sensorstream_encode`.
"""

from __future__ import annotations

import math

from drivers.phone.orientation import matrix_from_legacy_orientation, orientation_from_matrix
from drivers.phone.packets import PacketRejected, PhoneSample, checked_gravity, orientation_from_rotation_vector

GPS_BLH, ACCELEROMETER, GYROSCOPE, MAGNETOMETER, GPS_XYZ, GPS_VELOCITY, GPS_UTC_MS = 1, 3, 4, 5, 6, 7, 8
ORIENTATION, LINEAR_ACCELERATION, GRAVITY, ROTATION_VECTOR = 81, 82, 83, 84
_COMMON = {GPS_BLH: 3, ACCELEROMETER: 3, GYROSCOPE: 3, MAGNETOMETER: 3, GPS_XYZ: 3, GPS_VELOCITY: 3, GPS_UTC_MS: 1,
           ORIENTATION: 3, LINEAR_ACCELERATION: 3, GRAVITY: 3, ROTATION_VECTOR: 3}
LAYOUTS: dict[str, dict[int, int]] = {  # sensor id -> number of values, per layout
    "v1": {**_COMMON, 85: 1, 86: 1},
    "v2": {**_COMMON, 85: 9, 86: 4, 87: 1, 88: 1},
}
LEGACY_RANGES_DEG = ((0.0, 360.0), (-180.0, 180.0), (-90.0, 90.0))  # azimuth, pitch, roll of sensor 81
ROUNDING_DEG = 1e-3  # the app prints 3 decimals


def _blocks(values: list[float], counts: dict[int, int]) -> dict[int, tuple[float, ...]] | None:
    """Sensor id -> values when the fields after the timestamp fit ``counts`` exactly, else None."""
    blocks: dict[int, tuple[float, ...]] = {}
    i = 0
    while i < len(values):
        sensor = values[i]
        count = counts.get(int(sensor)) if sensor.is_integer() else None
        if count is None or i + 1 + count > len(values) or int(sensor) in blocks:
            return None
        blocks[int(sensor)] = tuple(values[i + 1: i + 1 + count])
        i += 1 + count
    return blocks


def _legacy_orientation(deg: tuple[float, ...]) -> tuple[float, float, float]:
    for name, value, (low, high) in zip(("azimuth", "pitch", "roll"), deg, LEGACY_RANGES_DEG, strict=True):
        if not low - ROUNDING_DEG <= value <= high + ROUNDING_DEG:
            raise PacketRejected("out_of_range", f"Sensorstream orientation (81) {name} {value:.4g} deg outside "
                                 f"[{low:g}, {high:g}]")
    return orientation_from_matrix(matrix_from_legacy_orientation(*(math.radians(v) for v in deg)))


def parse_sensorstream(text: str) -> PhoneSample:
    """One Sensorstream IMU+GPS line -> gravity (83) and orientation (84, else 81 converted)."""
    try:
        values = [float(p) for p in text.split(",")]
    except ValueError:
        raise PacketRejected("malformed", "Sensorstream packet is not comma-separated numbers") from None
    if not all(math.isfinite(v) for v in values):
        raise PacketRejected("non_finite", "Sensorstream packet holds a non-finite number")
    fits = [b for b in (_blocks(values[1:], counts) for counts in LAYOUTS.values()) if b is not None]
    if not fits:
        raise PacketRejected("malformed", "Sensorstream: an unknown sensor id, a repeated one or a wrong number of "
                             "values (ids 1, 3-8, 81-88)")
    used = {tuple(b.get(k) for k in (GRAVITY, ROTATION_VECTOR, ORIENTATION)) for b in fits}
    if len(used) > 1:
        raise PacketRejected("malformed", "Sensorstream: the line reads differently as layout v1 and v2")
    gravity_values, rotation, legacy = used.pop()
    gravity = checked_gravity(gravity_values) if gravity_values is not None else None
    if rotation is not None:
        orientation = orientation_from_rotation_vector(rotation)
    elif legacy is not None:
        orientation = _legacy_orientation(legacy)
    else:
        orientation = None
    if gravity is None and orientation is None:
        raise PacketRejected("ignored_sensor", "Sensorstream packet has no gravity (83) or orientation (84, 81): "
                             "tick Gravity and Rotation Vector in the app")
    return PhoneSample("sensorstream", phone_time_s=values[0], gravity_mps2=gravity, orientation_rad=orientation)

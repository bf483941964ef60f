"""What SensaGram or Sensorstream IMU+GPS would send for a sequence of phone poses (for the emulator and tests).

The phone is simulated as held still in each pose: the accelerometer and gravity sensors read the upward
reaction R^T (0, 0, g), the magnetometer R^T of a mid-latitude field, the gyroscope the rotation since the
previous pose; GPS fixes come once a second from a fixed place. The bytes are the apps' own
(:mod:`drivers.phone.sensagram`, :mod:`drivers.phone.sensorstream_encode`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from app.core.errors import ConfigError, UnknownNameError
from drivers.phone import sensagram
from drivers.phone.orientation import (
    STANDARD_GRAVITY,
    legacy_orientation_from_matrix,
    matrix_from_orientation,
    quaternion_from_matrix,
)
from drivers.phone.scripts import PhonePose
from drivers.phone.sensorstream_encode import GpsFix, StreamReading, encode_sensorstream

SENSORS: dict[str, tuple[str, ...]] = {  # app format -> sensors that can be ticked in the app
    "sensagram": ("accelerometer", "gravity", "rotation_vector", "gps"),
    "sensorstream": ("orientation", "linear_acceleration", "gravity", "rotation_vector", "pressure", "battery", "gps"),
    "sensorstream-v2": ("orientation", "linear_acceleration", "gravity", "rotation_vector", "pressure", "battery",
                        "gps"),
}
DEFAULT_SENSORS = ("gravity", "rotation_vector")
EARTH_FIELD_UT = np.array([0.0, 22.0, -40.0])  # East, North, Up [uT]
PLACE = (-27.4975, 153.0137, 30.0)  # latitude, longitude [deg], height [m] of the simulated GPS fixes


def _ecef_m(lat_deg: float, lon_deg: float, h_m: float) -> tuple[float, float, float]:
    a, e2 = 6378137.0, 6.69437999014e-3  # WGS84
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    n = a / math.sqrt(1 - e2 * math.sin(lat) ** 2)
    return ((n + h_m) * math.cos(lat) * math.cos(lon), (n + h_m) * math.cos(lat) * math.sin(lon),
            (n * (1 - e2) + h_m) * math.sin(lat))


class AppStream:
    """One app's datagrams for successive poses.

    Args:
        fmt: ``sensagram``, ``sensorstream`` (layout v1) or ``sensorstream-v2``.
        sensors: the sensors ticked in the app (see :data:`SENSORS`); Sensorstream always sends the
            accelerometer, gyroscope and magnetometer too.
        boot_ns: the phone's uptime at t = 0 [ns] (Android sensor timestamps count from boot).
        utc0_ms: wall-clock time at t = 0 [ms since 1970] for GPS fixes.
    """

    def __init__(self, fmt: str, sensors: Sequence[str] = DEFAULT_SENSORS, boot_ns: int = 3_600_000_000_000,
                 utc0_ms: int = 1_718_000_000_000) -> None:
        if fmt not in SENSORS:
            raise UnknownNameError("app format", fmt, SENSORS)
        unknown = set(sensors) - set(SENSORS[fmt])
        if unknown:
            raise ConfigError(f"{fmt} cannot stream {sorted(unknown)}; choose among {', '.join(SENSORS[fmt])}")
        self.fmt, self.sensors = fmt, frozenset(sensors)
        self.boot_ns, self.utc0_ms = boot_ns, utc0_ms
        self._previous: tuple[np.ndarray, float] | None = None
        self._next_fix_s = 0.0

    def _gyro(self, r: np.ndarray, t_s: float) -> np.ndarray:
        previous, self._previous = self._previous, (r, t_s)
        if previous is None or t_s <= previous[1]:
            return np.zeros(3)
        step = previous[0].T @ r  # rotation since the previous pose, in device axes
        return np.array([step[2, 1] - step[1, 2], step[0, 2] - step[2, 0], step[1, 0] - step[0, 1]]) / (
            2.0 * (t_s - previous[1]))

    def _fix_due(self, t_s: float) -> bool:
        if "gps" not in self.sensors or t_s < self._next_fix_s:
            return False
        self._next_fix_s = math.floor(t_s) + 1.0
        return True

    def datagrams(self, pose: PhonePose, t_s: float) -> list[bytes]:
        """The datagrams the app sends for ``pose`` at ``t_s`` [s] (its buttons are not sent: apps have none)."""
        r = matrix_from_orientation(pose.azimuth, pose.pitch, pose.roll)
        gravity = tuple(r.T @ np.array([0.0, 0.0, STANDARD_GRAVITY]))
        rotation = quaternion_from_matrix(r)
        stamp_ns = self.boot_ns + round(t_s * 1e9)
        gyro = tuple(self._gyro(r, t_s))
        fix = self._fix_due(t_s)
        if self.fmt == "sensagram":
            out = []
            for kind, values, name in (("android.sensor.accelerometer", gravity, "accelerometer"),
                                       (sensagram.GRAVITY, gravity, "gravity"),
                                       (sensagram.ROTATION_VECTOR, (*rotation, 0.2617994), "rotation_vector")):
                if name in self.sensors:
                    out.append(sensagram.encode_event(kind, stamp_ns, values))
            if fix:
                out.append(sensagram.encode_location(PLACE[1], PLACE[0], PLACE[2], self.utc0_ms + round(t_s * 1e3),
                                                     stamp_ns))
            return out
        ticked = self.sensors.__contains__
        reading = StreamReading(
            stamp_ns, accelerometer=gravity, gyroscope=gyro, magnetometer=tuple(r.T @ EARTH_FIELD_UT),
            gps=GpsFix(*PLACE, _ecef_m(*PLACE), (0.0, 0.0, 0.0), self.utc0_ms + round(t_s * 1e3)) if fix else None,
            orientation_deg=tuple(math.degrees(a) for a in legacy_orientation_from_matrix(r))
            if ticked("orientation") else None,
            linear_acceleration=(0.0, 0.0, 0.0) if ticked("linear_acceleration") else None,
            gravity=gravity if ticked("gravity") else None,
            rotation_vector=rotation[:3] if ticked("rotation_vector") else None,
            pressure_hpa=1013.25 if ticked("pressure") else None,
            battery_temp_c=31 if ticked("battery") else None)
        return [encode_sensorstream(reading, "v2" if self.fmt == "sensorstream-v2" else "v1")]

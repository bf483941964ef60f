"""Android orientation conventions: rotation vector, rotation matrix and azimuth/pitch/roll [rad].

The rotation matrix R maps Android device axes (x right, y up the screen, z out of the screen) to the world
(East, North, Up), as ``SensorManager.getRotationMatrixFromVector`` returns it. Azimuth, pitch and roll are
``SensorManager.getOrientation``'s: azimuth = atan2(R01, R11) (heading of the device's y axis, clockwise from
north), pitch = asin(-R21) (positive with the top edge tipped down), roll = atan2(-R20, R22). Equivalently
R = Rz(-azimuth) Rx(-pitch) Ry(roll). The gravity sensor reads the upward reaction, R^T (0, 0, g).
"""

from __future__ import annotations

import math

import numpy as np

STANDARD_GRAVITY = 9.80665  # [m/s^2]


def matrix_from_quaternion(x: float, y: float, z: float, w: float) -> np.ndarray:
    """R (3, 3) from a unit quaternion (the rotation vector's x, y, z and w = cos(theta / 2))."""
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def orientation_from_matrix(r: np.ndarray) -> tuple[float, float, float]:
    """(azimuth, pitch, roll) [rad] of R (3, 3), as Android's getOrientation computes them."""
    azimuth = math.atan2(r[0, 1], r[1, 1])
    pitch = math.asin(max(-1.0, min(1.0, -r[2, 1])))
    roll = math.atan2(-r[2, 0], r[2, 2])
    return azimuth, pitch, roll


def _rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def matrix_from_orientation(azimuth: float, pitch: float, roll: float) -> np.ndarray:
    """R (3, 3) = Rz(-azimuth) Rx(-pitch) Ry(roll) for angles [rad]."""
    return _rz(-azimuth) @ _rx(-pitch) @ _ry(roll)


def legacy_orientation_from_matrix(r: np.ndarray) -> tuple[float, float, float]:
    """Android's legacy orientation sensor (``TYPE_ORIENTATION``; Sensorstream's 81) [rad] of R (3, 3).

    AOSP ``OrientationSensor::process`` computes, from the same fused attitude as the rotation vector,
    azimuth = atan2(-R10, R00) in [0, 2 pi), pitch = atan2(-R21, R22) and roll = asin(R20) in [-pi/2, pi/2]
    (R as here: device -> world). It is not ``getOrientation``: roll has the opposite sign and the azimuth is
    the heading of the device's x axis, which differs once the device is both tilted and rolled.
    """
    azimuth = math.atan2(-r[1, 0], r[0, 0]) % (2.0 * math.pi)
    return azimuth, math.atan2(-r[2, 1], r[2, 2]), math.asin(max(-1.0, min(1.0, r[2, 0])))


def matrix_from_legacy_orientation(azimuth: float, pitch: float, roll: float) -> np.ndarray:
    """R (3, 3) = Rz(-azimuth) Ry(-roll) Rx(-pitch): the inverse of :func:`legacy_orientation_from_matrix`."""
    return _rz(-azimuth) @ _ry(-roll) @ _rx(-pitch)


def quaternion_from_matrix(r: np.ndarray) -> tuple[float, float, float, float]:
    """Unit quaternion (x, y, z, w) with w >= 0 of R (3, 3) (Shepperd's method)."""
    trace = float(np.trace(r))
    if trace > 0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = ((r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s)
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(max(1e-12, 1.0 + r[i, i] - r[j, j] - r[k, k]))
        v = [0.0, 0.0, 0.0]
        v[i] = 0.25 * s
        v[j] = (r[j, i] + r[i, j]) / s
        v[k] = (r[k, i] + r[i, k]) / s
        q = (v[0], v[1], v[2], (r[k, j] - r[j, k]) / s)
    return tuple(float(c) for c in (q if q[3] >= 0 else [-c for c in q]))


def gravity_from_orientation(azimuth: float, pitch: float, roll: float) -> np.ndarray:
    """What the gravity sensor reads [m/s^2] (3,) in device axes for this orientation [rad]."""
    return matrix_from_orientation(azimuth, pitch, roll).T @ np.array([0.0, 0.0, STANDARD_GRAVITY])


def wrap_angle(angle: float) -> float:
    """``angle`` [rad] wrapped into [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi

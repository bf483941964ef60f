"""From the phone's gravity, heading and buttons to a normalised base-frame twist (seed section 4.6.4.3).

Arrows move the tool along the line the device's top edge points at. ``az0``, the heading of the first valid
reading, is the manipulator's +y; x is to its right, z up. For a forward press:

- ``seed`` (as written): dx = (1 - g_y/g) sin(az - az0), dy = (1 - g_y/g) cos(az - az0), dz = g_y/g. Not a
  unit vector: at 45 deg elevation it points 67.5 deg up with length 0.77, pointing down makes it length 2
  (clipped to [-1, 1] per component, as every normalised twist is).
- ``unit`` (default): e = asin(g_y/g), the measured pitch of the top edge above the horizon;
  d = (cos e sin(az - az0), cos e cos(az - az0), sin e), always of length 1 and exactly along the device.

Backward negates the direction; both arrows together cancel. While the Orientation button is held the change
of azimuth, pitch and roll since the press, times ``orientation_gain`` [1/rad], is the angular command:
w = gain * (-d_pitch, d_roll, -d_azimuth) about base x, y, z (right-handed, so the tool turns the way the
phone does). ``unit`` also turns the x/y pair by the heading at the press, so a phone held turned away from
az0 still pitches about its own axis; ``seed`` uses the differences as they are.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from app.core.errors import UnknownNameError
from drivers.phone.orientation import wrap_angle
from drivers.phone.packets import PhoneButtons

Direction = Callable[[tuple[float, float, float], float], np.ndarray]


def seed_direction(gravity_mps2: tuple[float, float, float], heading_rad: float) -> np.ndarray:
    """The seed's line of action (3,) for gravity [m/s^2] and heading az - az0 [rad] (see module docstring)."""
    r = gravity_mps2[1] / math.sqrt(sum(g * g for g in gravity_mps2))
    return np.array([(1 - r) * math.sin(heading_rad), (1 - r) * math.cos(heading_rad), r])


def unit_direction(gravity_mps2: tuple[float, float, float], heading_rad: float) -> np.ndarray:
    """Unit line of action (3,) from the measured pitch of the device's y axis and heading [rad]."""
    r = gravity_mps2[1] / math.sqrt(sum(g * g for g in gravity_mps2))
    e = math.asin(max(-1.0, min(1.0, r)))
    return np.array([math.cos(e) * math.sin(heading_rad), math.cos(e) * math.cos(heading_rad), math.sin(e)])


DIRECTIONS: dict[str, Direction] = {"seed": seed_direction, "unit": unit_direction}


class PhoneMapper:
    """Stateful mapping (heading reference, orientation-button reference) from readings to a twist.

    Args:
        mapping: ``seed`` or ``unit``.
        orientation_gain: angular command per radian of phone rotation [1/rad].
    """

    def __init__(self, mapping: str = "unit", orientation_gain: float = 2.0) -> None:
        if mapping not in DIRECTIONS:
            raise UnknownNameError("phone mapping", mapping, DIRECTIONS)
        self.mapping = mapping
        self.direction = DIRECTIONS[mapping]
        self.orientation_gain = orientation_gain
        self.azimuth0: float | None = None
        self._pressed_at: tuple[float, float, float] | None = None

    def forget_press(self) -> None:
        """Drop the Orientation button's reference (a new phone's angles must not be compared with it)."""
        self._pressed_at = None

    def twist(self, gravity_mps2: tuple[float, float, float], orientation_rad: tuple[float, float, float],
              buttons: PhoneButtons) -> np.ndarray:
        """The normalised twist (6,) [linear x, y, z; angular x, y, z] in the base frame."""
        azimuth, pitch, roll = orientation_rad
        if self.azimuth0 is None:
            self.azimuth0 = azimuth
        heading = wrap_angle(azimuth - self.azimuth0)
        out = np.zeros(6)
        sense = float(buttons.forward) - float(buttons.backward)
        if sense:
            out[:3] = sense * self.direction(gravity_mps2, heading)
        if not buttons.orientation:
            self._pressed_at = None
        else:
            if self._pressed_at is None:
                self._pressed_at = (azimuth, pitch, roll)
            a0, p0, r0 = self._pressed_at
            about_x, about_y = -wrap_angle(pitch - p0), wrap_angle(roll - r0)
            if self.mapping == "unit":  # device x and y axes in base axes at the press heading
                h = wrap_angle(a0 - self.azimuth0)
                about_x, about_y = (about_x * math.cos(h) + about_y * math.sin(h),
                                    -about_x * math.sin(h) + about_y * math.cos(h))
            out[3:] = self.orientation_gain * np.array([about_x, about_y, -wrap_angle(azimuth - a0)])
        return np.clip(out, -1.0, 1.0)

"""The phone's latest readings and when each arrived (the driver's monotonic clock [s])."""

from __future__ import annotations

import math

from drivers.phone.packets import BUTTON_NAMES, PhoneButtons, PhoneSample

Vec3 = tuple[float, float, float]


class Readings:
    """Latest gravity [m/s^2], orientation (azimuth, pitch, roll) [rad] and packet buttons, with arrival times."""

    def __init__(self) -> None:
        self.gravity: tuple[Vec3, float] | None = None
        self.orientation: tuple[Vec3, float] | None = None
        self.buttons: tuple[PhoneButtons, float] | None = None
        self.phone_time_s = math.nan

    def store(self, sample: PhoneSample, t_s: float) -> None:
        """Keep what ``sample`` carries, as read at ``t_s``."""
        if sample.gravity_mps2 is not None:
            self.gravity = (sample.gravity_mps2, t_s)
        if sample.orientation_rad is not None:
            self.orientation = (sample.orientation_rad, t_s)
        if sample.buttons is not None:
            self.buttons = (sample.buttons, t_s)
        if sample.phone_time_s is not None:
            self.phone_time_s = sample.phone_time_s

    def clear(self) -> None:
        """Forget everything (a new phone is about to pair)."""
        self.gravity = self.orientation = self.buttons = None

    @property
    def complete(self) -> bool:
        """Both a gravity and an orientation reading have arrived."""
        return self.gravity is not None and self.orientation is not None

    def fresh(self, t_s: float, max_age_s: float) -> bool:
        """Both readings are at most ``max_age_s`` [s] old."""
        return (self.gravity is not None and self.orientation is not None
                and t_s - self.gravity[1] <= max_age_s and t_s - self.orientation[1] <= max_age_s)

    def missing(self) -> list[str]:
        """The readings that never arrived."""
        return [name for name, r in (("gravity", self.gravity), ("orientation", self.orientation)) if r is None]

    def packet_buttons(self, t_s: float, max_age_s: float) -> PhoneButtons:
        """The packets' buttons, released when older than ``max_age_s`` [s] (or never sent)."""
        if self.buttons is None or t_s - self.buttons[1] > max_age_s:
            return PhoneButtons()
        return self.buttons[0]

    def raw_state(self) -> dict[str, float]:
        """The readings as recorded under ``/input/phone/*``."""
        state: dict[str, float] = {"phone_time_s": self.phone_time_s}
        if self.gravity is not None:
            state.update(zip(("gravity_x_mps2", "gravity_y_mps2", "gravity_z_mps2"), self.gravity[0], strict=True))
        if self.orientation is not None:
            state.update(zip(("azimuth_rad", "pitch_rad", "roll_rad"), self.orientation[0], strict=True))
        if self.buttons is not None:
            state.update({f"button_{k}": float(getattr(self.buttons[0], k)) for k in BUTTON_NAMES})
        return state

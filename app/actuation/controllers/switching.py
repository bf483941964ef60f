"""Variable-structure controllers (B.4.3-B.4.5): sliding mode and bang-bang on sigma = C e + de/dt.

Here e = q - q_ref [rad] and de/dt = qd - qd_ref [rad/s]; the switching line sigma = 0 passes through
the origin of the phase plane with slope -C.
"""

from __future__ import annotations

import numpy as np

from app.actuation.controllers.base import ControlInput, JointController
from app.core.errors import ConfigError


def _slope(owner: str, value: float | np.ndarray) -> np.ndarray:
    """The switching line's slope C [1/s] > 0, scalar or one per joint."""
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)) or not np.all(arr > 0):
        raise ConfigError(f"{owner}: slope_per_s must be > 0 [1/s], got {value!r}")
    return arr


def _switching(inp: ControlInput, slope: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    e = inp.q - inp.q_ref
    return e, slope * e + (inp.qd - inp.qd_ref)


class SlidingModeController(JointController):
    """u = -psi e (Bengiamin and Kauffman 1984), psi = k1 where e sigma > 0, else k2, as a speed demand.

    Args:
        slope_per_s: C [1/s], the switching line's slope.
        gain_inside_per_s, gain_outside_per_s: k1 and k2 [1/s] (the seed used 1 and -1).
    """

    name = "sliding_mode"

    def __init__(self, n: int, slope_per_s: float | np.ndarray = 10.0, gain_inside_per_s: float | np.ndarray = 1.0,
                 gain_outside_per_s: float | np.ndarray = -1.0, deadband_rad: float = 0.0) -> None:
        super().__init__(n, deadband_rad)
        self.slope = _slope(self.name, slope_per_s)
        self.k1, self.k2 = np.asarray(gain_inside_per_s, dtype=float), np.asarray(gain_outside_per_s, dtype=float)

    def drive(self, inp: ControlInput) -> np.ndarray:
        e, sigma = _switching(inp, self.slope)
        psi = np.where(e * sigma > 0, self.k1, self.k2)
        return inp.to_spool(inp.qd_ref - psi * e)


class BangBangController(JointController):
    """Full drive towards the switching line: spool = -drive sign(sigma) (sliding mode with infinite gain).

    Args:
        slope_per_s: C [1/s].
        drive: spool magnitude in (0, 1] (1 = full valve opening).
    """

    name = "bang_bang"

    def __init__(self, n: int, slope_per_s: float | np.ndarray = 10.0, drive: float = 1.0,
                 deadband_rad: float = 0.0) -> None:
        super().__init__(n, deadband_rad)
        if not 0 < drive <= 1:
            raise ConfigError(f"bang_bang: drive must lie in (0, 1] (fraction of full spool), got {drive!r}")
        self.slope, self.level = _slope(self.name, slope_per_s), float(drive)

    def drive(self, inp: ControlInput) -> np.ndarray:
        _, sigma = _switching(inp, self.slope)
        return -self.level * np.sign(sigma) * inp.spool_sign

"""Session metrics: tracking of commanded vs achieved twist, joint speed ratios, counters."""

from __future__ import annotations

import numpy as np


class TwistTracking:
    """Compares commanded and achieved tool twists, both normalised by the configured maxima.

    ``mean_cosine`` is the mean cosine between the two over ticks with a command; ``off_axis_ratio``
    is the summed achieved motion perpendicular to the command over the summed motion along it.
    """

    def __init__(self, max_linear_mps: float, max_angular_radps: float) -> None:
        self.scale = 1.0 / np.array([max_linear_mps] * 3 + [max_angular_radps] * 3)
        self.cosine_sum = 0.0  # running sums, not per-tick lists: a session's memory stays flat
        self.commanded_ticks = 0
        self.along = 0.0
        self.across = 0.0

    def add(self, commanded: np.ndarray, achieved: np.ndarray) -> None:
        """Add one tick: commanded and achieved world-frame twists (6,) [m/s, rad/s]."""
        c, a = commanded * self.scale, achieved * self.scale
        cn = float(np.linalg.norm(c))
        if cn < 1e-9:
            return
        u = c / cn
        along = float(a @ u)
        across = float(np.linalg.norm(a - along * u))
        an = float(np.linalg.norm(a))
        self.cosine_sum += along / an if an > 1e-12 else 0.0
        self.commanded_ticks += 1
        self.along += max(along, 0.0)
        self.across += across

    def summary(self) -> dict[str, float | None]:
        """mean_cosine and off_axis_ratio (None when nothing was commanded)."""
        if not self.commanded_ticks:
            return {"mean_cosine": None, "off_axis_ratio": None}
        ratio = self.across / self.along if self.along > 0 else None
        return {"mean_cosine": self.cosine_sum / self.commanded_ticks, "off_axis_ratio": ratio}

"""Session metrics: tracking of commanded vs achieved twist, joint speed ratios, counters."""

from __future__ import annotations

import math

import numpy as np

SETTLE_S = 0.5  # [s] ticks this soon after a command change are transients, not tracking
CHANGE = 0.05  # [-] a command change: the normalised commanded twist moved this far from its segment's start


class TwistTracking:
    """Compares commanded and achieved tool twists, both normalised by the configured maxima.

    Over every tick with a command: ``mean_cosine`` is the mean cosine between the two, and ``off_axis_ratio``
    the summed achieved motion perpendicular to the command over the summed motion along it.

    Tick by tick after settling (what the arm, not the operator, limits): a *segment* is a run of ticks whose
    commanded twist stays within ``CHANGE`` of the segment's first one; its ticks later than ``SETTLE_S`` after
    the segment began are *settled*. ``settled_off_axis_ratio`` is the off-axis ratio over the settled ticks,
    and ``speed_ripple`` the RMS over them of the achieved speed along the command, as a fraction of the
    commanded speed, about its segment's mean (a shaking arm has ripple; a slow but steady one does not).
    ``settled_ticks`` counts them.
    """

    def __init__(self, max_linear_mps: float, max_angular_radps: float, tick_s: float = 0.01) -> None:
        self.scale = 1.0 / np.array([max_linear_mps] * 3 + [max_angular_radps] * 3)
        self.cosine_sum = 0.0  # running sums, not per-tick lists: a session's memory stays flat
        self.commanded_ticks = 0
        self.along = 0.0
        self.across = 0.0
        self.settle_ticks = round(SETTLE_S / tick_s)
        self._start: np.ndarray | None = None  # the segment's first normalised command
        self._age = 0  # ticks since the segment began
        self._seg = [0.0, 0.0, 0.0]  # settled ticks in the segment: count, sum and sum of squares of the speed ratio
        self._ripple_sq = 0.0  # sum over ended segments of count * variance
        self.settled = [0.0, 0.0, 0.0]  # settled ticks overall: count, along, across (plain floats: every tick)

    def add(self, commanded: np.ndarray, achieved: np.ndarray) -> None:
        """Add one tick: commanded and achieved world-frame twists (6,) [m/s, rad/s]."""
        c, a = commanded * self.scale, achieved * self.scale
        cn = math.sqrt(c.dot(c))  # ||c||: np.linalg.norm's arithmetic (dot, then sqrt) without its wrapper
        if cn < 1e-9 or not np.isfinite(a).all():
            self._end_segment()
            return
        u = c / cn
        along = float(a @ u)
        off = a - along * u
        across = math.sqrt(off.dot(off))
        an = math.sqrt(a.dot(a))
        self.cosine_sum += along / an if an > 1e-12 else 0.0
        self.commanded_ticks += 1
        self.along += max(along, 0.0)
        self.across += across
        if self._start is None:
            moved = True
        else:
            step = c - self._start
            moved = math.sqrt(step.dot(step)) > CHANGE
        if moved:
            self._end_segment()
            self._start = c
        self._age += 1
        if self._age > self.settle_ticks:
            ratio = along / cn
            seg, settled = self._seg, self.settled
            seg[0] += 1.0
            seg[1] += ratio
            seg[2] += ratio * ratio
            settled[0] += 1.0
            settled[1] += max(along, 0.0)
            settled[2] += across

    def _end_segment(self) -> None:
        count, total, squares = self._seg
        if count > 1:
            self._ripple_sq += max(squares - total * total / count, 0.0)
        self._seg = [0.0, 0.0, 0.0]
        self._start, self._age = None, 0

    def summary(self) -> dict[str, float | None]:
        """mean_cosine, off_axis_ratio, settled_off_axis_ratio, speed_ripple (None when there is nothing to
        measure) and settled_ticks."""
        count, along, across = self.settled
        pending = list(self._seg)
        ripple_sq = self._ripple_sq
        if pending[0] > 1:
            ripple_sq += max(pending[2] - pending[1] ** 2 / pending[0], 0.0)
        settled = {"settled_off_axis_ratio": across / along if along > 0 else None,
                   "speed_ripple": float(np.sqrt(ripple_sq / count)) if count > 0 else None,
                   "settled_ticks": int(count)}
        if not self.commanded_ticks:
            return {"mean_cosine": None, "off_axis_ratio": None} | settled
        ratio = self.across / self.along if self.along > 0 else None
        return {"mean_cosine": self.cosine_sum / self.commanded_ticks, "off_axis_ratio": ratio} | settled

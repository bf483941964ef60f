"""Cycle timer: wall time per loop section and overruns (ticks whose work exceeded the tick period)."""

from __future__ import annotations

import time
from array import array

import numpy as np


class _Section:
    """The context manager of one named section (a class: ~0.8 us a use against ~2.5 us for a generator one)."""

    __slots__ = ("_name", "_t0", "_totals")

    def __init__(self, totals: dict[str, float], name: str) -> None:
        self._totals, self._name, self._t0 = totals, name, 0.0

    def __enter__(self) -> None:
        self._t0 = time.perf_counter()

    def __exit__(self, *exc: object) -> None:
        totals = self._totals
        totals[self._name] = totals.get(self._name, 0.0) + time.perf_counter() - self._t0


class CycleTimer:
    """Accumulates per-section wall time [s] and counts ticks longer than ``period_s`` [s]."""

    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        self.totals: dict[str, float] = {}
        self.ticks = 0
        self.overruns = 0
        self._tick_start = 0.0
        self.tick_times = array("d")  # [s] per tick: 8 bytes each, so an hour-long session holds ~3 MB
        self._sections: dict[str, _Section] = {}

    def section(self, name: str) -> _Section:
        """Time the enclosed block (``with timer.section(name):``) under ``name``; not reentrant per name."""
        sec = self._sections.get(name)
        if sec is None:
            sec = self._sections[name] = _Section(self.totals, name)
        return sec

    def start_tick(self) -> None:
        """Mark the start of a control tick."""
        self._tick_start = time.perf_counter()

    def end_tick(self) -> float:
        """Mark the end of a tick; returns its duration [s] and counts an overrun if it exceeded the period."""
        dt = time.perf_counter() - self._tick_start
        self.ticks += 1
        self.tick_times.append(dt)
        if dt > self.period_s:
            self.overruns += 1
        return dt

    def report(self) -> dict[str, float]:
        """Mean microseconds per tick for each section, plus tick p50/p99 [us]."""
        n = max(self.ticks, 1)
        out = {f"{name}_us": 1e6 * total / n for name, total in self.totals.items()}
        if self.tick_times:
            arr = np.frombuffer(self.tick_times, dtype=float)
            out["tick_p50_us"] = float(1e6 * np.percentile(arr, 50))
            out["tick_p99_us"] = float(1e6 * np.percentile(arr, 99))
        return out

"""A minimal progress bar on stderr for long headless runs (sim time against the session duration)."""

from __future__ import annotations

import sys
from typing import TextIO


class ProgressBar:
    """Shows ``[#####.....]  42%  12.6/30.0 s`` on ``stream``; redraws only when the percentage changes."""

    def __init__(self, total_s: float, stream: TextIO | None = None, width: int = 30) -> None:
        self.total_s = total_s
        self.stream = stream or sys.stderr
        self.width = width
        self._last = -1
        self._tty = self.stream.isatty()

    def update(self, done_s: float) -> None:
        """Redraw for ``done_s`` [s] of simulated time."""
        pct = min(100, int(100 * done_s / self.total_s))
        if pct == self._last or (not self._tty and pct % 10):
            return
        self._last = pct
        fill = self.width * pct // 100
        line = f"[{'#' * fill}{'.' * (self.width - fill)}] {pct:3d}%  {done_s:.1f}/{self.total_s:.1f} s"
        self.stream.write(("\r" + line) if self._tty else line + "\n")
        self.stream.flush()

    def close(self) -> None:
        """End the bar's line."""
        if self._tty and self._last >= 0:
            self.stream.write("\n")
            self.stream.flush()

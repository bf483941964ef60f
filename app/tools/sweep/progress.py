"""The sweep's progress bar on stderr: runs done of those to do, failures, elapsed time and ETA."""

from __future__ import annotations

import sys
import time
from typing import TextIO


def clock(seconds: float) -> str:
    """``seconds`` as H:MM:SS (or M:SS under an hour)."""
    s = round(seconds)
    h, m = divmod(s // 60, 60)
    return f"{h}:{m:02d}:{s % 60:02d}" if h else f"{m}:{s % 60:02d}"


class SweepProgress:
    """``[#####.....] 4/10 runs, 1 failed, 3 skipped  0:12 elapsed, ETA 0:18``.

    The ETA is the mean wall time per finished run so far times the runs left (runs overlap on parallel
    workers, so it already accounts for them). On a terminal the bar redraws in place; in a log, one line per run.
    """

    def __init__(self, total: int, skipped: int = 0, stream: TextIO | None = None, width: int = 24) -> None:
        self.total, self.skipped, self.width = total, skipped, width
        self.done = self.failed = 0
        self.stream = stream or sys.stderr
        self._tty = self.stream.isatty()
        self._start = time.perf_counter()

    def line(self) -> str:
        """The bar's current text."""
        elapsed = time.perf_counter() - self._start
        fill = self.width * self.done // self.total if self.total else self.width
        eta = clock(elapsed / self.done * (self.total - self.done)) if self.done else "?"
        skipped = f", {self.skipped} skipped (done before)" if self.skipped else ""
        return (f"sweep [{'#' * fill}{'.' * (self.width - fill)}] {self.done}/{self.total} runs, {self.failed} failed"
                f"{skipped}  {clock(elapsed)} elapsed, ETA {eta}")

    def start(self) -> None:
        """Show the bar before the first run ends."""
        self._write()

    def update(self, failed: bool) -> None:
        """Count one finished run and redraw."""
        self.done += 1
        self.failed += int(failed)
        self._write()

    def close(self) -> None:
        """End the bar's line."""
        if self._tty:
            self.stream.write("\n")
            self.stream.flush()

    def _write(self) -> None:
        self.stream.write(("\r" + self.line()) if self._tty else self.line() + "\n")
        self.stream.flush()

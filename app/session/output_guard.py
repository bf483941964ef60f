"""Watching a session's outputs while it runs, so a full disk ends the run cleanly with its metrics.

Every ``period_s`` of loop time :class:`OutputGuard` checks that each output's filesystem keeps at least
``reserve_bytes`` free (room for the metrics and the recording's footer) and that the recording's writer is
still alive (Rerun's file writer stops on a write error and only logs it). The first problem is a one-line
message naming the flag; the loop logs it as an ``output_error`` event, ends the run with ``end_reason``
``output_error`` and puts the message in the metrics.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

from app.core.errors import OutputError

RESERVE_BYTES = 16 * 2**20  # free space [bytes] an output's filesystem must keep while the session runs
PERIOD_S = 2.0  # [s] of loop time between checks


def free_bytes(path: Path) -> int:
    """Free space [bytes] for unprivileged writers on the filesystem that holds ``path`` (or its nearest
    existing folder)."""
    folder = Path(path).absolute().parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    st = os.statvfs(folder)
    return st.f_bavail * st.f_frsize


def check_space(outputs: dict[str, Path | None], reserve_bytes: int = RESERVE_BYTES) -> str | None:
    """The first output (flag -> path) whose filesystem has less than ``reserve_bytes`` free, as a message."""
    for flag, path in outputs.items():
        if path is None:
            continue
        free = free_bytes(path)
        if free < reserve_bytes:
            return (f"{flag} {path}: the disk is full ({free / 2**20:.1f} MB free, {reserve_bytes / 2**20:.0f} MB "
                    "needed); free some space or write to another disk")
    return None


def describe(exc: OSError, flag: str, path: Path | None) -> OutputError:
    """An OutputError naming ``flag`` for an OSError raised while writing ``path``."""
    where = f"{flag} {path}" if path is not None else flag
    return OutputError(f"{where} could not be written ({exc.strerror or exc}); the session stopped here")


class OutputGuard:
    """Periodic checks of a session's outputs (module docstring).

    Args:
        outputs: flag -> path of what the session writes (None: not written).
        reserve_bytes: free space each output's filesystem must keep [bytes].
        period_s: loop time [s] between checks.
    """

    def __init__(self, outputs: dict[str, Path | None], reserve_bytes: int = RESERVE_BYTES,
                 period_s: float = PERIOD_S) -> None:
        self.outputs = {flag: Path(path) for flag, path in outputs.items() if path is not None}
        self.reserve_bytes, self.period_s = reserve_bytes, period_s
        self._next_s = period_s

    def check(self, time_s: float, writer: Callable[[], str | None] = lambda: None) -> str | None:
        """At the loop time ``time_s`` [s]: the first problem (None: none, or not yet due). ``writer`` reports the
        recording writer's own failure, if any (``RecordingSink.problem``)."""
        if time_s < self._next_s - 1e-9:
            return None
        self._next_s = time_s + self.period_s
        writer_problem = writer()
        if writer_problem is not None:
            cause = check_space(self.outputs, self.reserve_bytes) or writer_problem
            return (f"--record {self.outputs.get('--record', '')} stopped being written at {time_s:.2f} s: {cause}; "
                    "repair it with 'python main.py repair'")
        return check_space(self.outputs, self.reserve_bytes)

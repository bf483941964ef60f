"""Rerun's file writer as the recorder sees it: flushes with bounded waits, and whether the writer died.

Rerun's file sink writes on a thread of its own and only logs a write error (a full disk). It then answers a flush
with an error, or, when it died mid-flush, with nothing at all. :class:`FileWriter` takes it for dead on an
error, on ``STALL_LIMIT_S`` of flush waits that timed out in a row, or when the file stopped growing while blocks
were sent; the session's output guard reports :meth:`FileWriter.problem` and ends the run.
"""

from __future__ import annotations

import threading
from pathlib import Path

import rerun as rr

from app.core.errors import OutputError

CLOSE_TIMEOUT_S = 10.0  # [s] wall time the last flush may wait (a healthy writer has a block or two left)
DEAD_WRITER_WAIT_S = 2.0  # [s] wall time a dead writer's disconnect is given
STALL_LIMIT_S = 2.0  # [s] flush waits timing out in a row before the writer is taken for dead
STALL_SIM_S = 1.5  # [s] simulated time of blocks sent without the file growing: the writer is dead (the
# recorder's blocks are synced within 0.25 s: a healthy writer is never that far behind)


class FileWriter:
    """Flushes ``rec`` (a RecordingStream saving to ``path``) and tells whether its file writer still works.

    Args:
        block_s: simulated time [s] per block the recorder sends (``sent_block``): blocks covering
            ``STALL_SIM_S`` (at least three) sent without the file growing mean the writer is dead.
    """

    def __init__(self, rec: rr.RecordingStream, path: Path, block_s: float = 0.06) -> None:
        self.rec, self.path, self.stall_blocks = rec, path, max(3, round(STALL_SIM_S / block_s))
        self.failure: str | None = None  # why the writer is taken for dead (None: it works)
        self._stalled_s = 0.0  # [s] wall time of the flush waits that timed out in a row
        self._blocks_sent = 0
        self._seen_size, self._blocks_at_growth = 0, 0  # the file's size [bytes] and blocks sent when it grew

    def sent_block(self) -> None:
        """Count one block handed to the writer (the file should grow)."""
        self._blocks_sent += 1

    def sync(self, timeout_s: float) -> None:
        """Flush what was sent to the file, waiting at most ``timeout_s`` [s] of wall time (0: hand it over
        without waiting). Nothing is done once the writer is dead."""
        if self.failure is not None:
            return
        try:
            self.rec.flush(timeout_sec=timeout_s)
            self._stalled_s = 0.0
        except RuntimeError as exc:
            if "timed out" not in str(exc):
                self.failure = str(exc)
                return
            self._stalled_s += timeout_s
            if self._stalled_s >= STALL_LIMIT_S:
                self.failure = f"the file writer wrote nothing for {self._stalled_s:.0f} s of waiting"

    def problem(self, timeout_s: float) -> str | None:
        """Why the file stopped being written, or None while it is healthy; waits at most ``timeout_s`` [s] (a
        busy writer is not a broken one)."""
        if self.failure is None:
            try:
                self.rec.flush(timeout_sec=timeout_s)
            except RuntimeError as exc:
                if "timed out" not in str(exc):
                    self.failure = str(exc)
        if self.failure is None:  # a writer that died mid-flush may answer nothing: the file stops growing
            size = self.path.stat().st_size if self.path.exists() else 0
            if size > self._seen_size:
                self._seen_size, self._blocks_at_growth = size, self._blocks_sent
            elif self._blocks_sent - self._blocks_at_growth >= self.stall_blocks:
                self.failure = f"the file stopped growing: {self.stall_blocks} blocks sent since it last did"
        if self.failure is None:
            return None
        return f"Rerun's file writer failed ({self.failure}; its reason is logged above)"

    def finish(self) -> None:
        """The last flush and the file's end. Raises OutputError (with the repair command) when a writer that
        seemed healthy cannot finish; a dead writer's disconnect, which can wait forever, is left waiting on a
        daemon thread and Rerun's exit handler (which would wait too) is dropped, so the session still ends."""
        dead = self.failure is not None
        try:
            self.rec.flush(timeout_sec=1.0 if dead else CLOSE_TIMEOUT_S)
        except RuntimeError as exc:
            if not dead:
                self.failure = str(exc)
                raise OutputError(f"{self.path} could not be finished ({exc}); mend it with: python main.py "
                                  f"repair '{self.path}'") from None
        finally:
            if self.failure is None:
                self.rec.disconnect()
            else:
                closer = threading.Thread(target=self.rec.disconnect, name="rerun-disconnect", daemon=True)
                closer.start()
                closer.join(DEAD_WRITER_WAIT_S)
                if closer.is_alive():
                    rr.unregister_shutdown()

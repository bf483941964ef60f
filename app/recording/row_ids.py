"""Row and chunk ids the recorder mints for its blocks' record batches (instead of Rerun's), so they compress."""

from __future__ import annotations

import os
import time

import numpy as np
import pyarrow as pa


class RowIds:
    """Row and chunk ids for the blocks' batches, minted here rather than by Rerun (a batch that names its chunk id
    and row ids is kept as it is: ``rerun.chunk.Chunk.from_record_batch``).

    An id is a Rerun TUID, 16 bytes big-endian: a time [ns since the epoch] and a counter. Rerun mints a fresh time
    every few rows, so consecutive row ids differ in several bytes; here the time is taken again only after
    ``REFRESH_S`` of wall time and the counter runs on through every batch, so an entity's consecutive rows differ
    in their last byte or two and the compacted file stores a row id in ~4 bytes instead of ~6 (rows every tick
    on ten to twenty entities: 0.1-0.2 MB per simulated minute). Ids only ever grow, as Rerun's do.
    """

    REFRESH_S = 10.0  # [s] wall time after which the ids' time is taken again

    def __init__(self) -> None:
        self._time_ns = time.time_ns()
        self._next = int.from_bytes(os.urandom(8), "big") >> 2  # a random start with room to count
        self._ids = np.empty((0, 2), dtype=">u8")

    def _refresh(self) -> None:
        now = time.time_ns()
        if now - self._time_ns >= self.REFRESH_S * 1e9:
            self._time_ns = now

    def take(self, count: int) -> pa.Array:
        """``count`` new row ids (FixedSizeBinary(16))."""
        self._refresh()
        if len(self._ids) < count:
            self._ids = np.empty((count, 2), dtype=">u8")
        ids = self._ids[:count]
        ids[:, 0] = self._time_ns
        ids[:, 1] = np.arange(self._next, self._next + count, dtype=np.uint64)
        self._next += count
        return pa.FixedSizeBinaryArray.from_buffers(ROW_ID_FIELD.type, count, [None, pa.py_buffer(ids.tobytes())])

    def chunk_id(self) -> str:
        """A new chunk id (a TUID like the row ids), as Rerun writes it in a batch's metadata."""
        self._next += 1
        return f"chunk_{self._time_ns:016X}{self._next - 1:016X}"


ROW_ID_FIELD = pa.field("rerun.controls.RowId", pa.binary(16), nullable=False, metadata={"rerun:kind": "control"})

"""Reading a recording's series back: ``read_series(rrd)`` gives every per-tick series by its path
(``/telemetry/joints/q`` -> sim times [s] and values), from recordings of every layout: the columnar one
(series as ``series:<rest>`` components of ``/telemetry``, ``/input``, ``/feedback``: :mod:`app.recording.columns`;
each row one fixed-size list of values, or in recordings before that a list of scalars) and the older one with one
``Scalars`` entity per series. Reader examples: docs/recording.md.
"""

from __future__ import annotations

import warnings
from collections.abc import Collection
from pathlib import Path

import numpy as np

from app.core.errors import ConfigError
from app.recording.columns import SCALARS, TIMELINE, join


def _rows(column: object) -> tuple[np.ndarray, np.ndarray]:
    """(present, values (rows, width)) of a list column; rows without a value are left out of ``values``."""
    rows = column.to_pylist()
    present = np.array([r is not None for r in rows], dtype=bool)
    values = np.array([r for r in rows if r is not None], dtype=float)
    return present, values.reshape(int(present.sum()), -1)


def read_series(rrd: Path, paths: Collection[str] | None = None) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The series ``paths`` of the recording ``rrd`` (None: every series): path -> (sim times [s] (T,), values
    (T, k)), sorted by time. Raises ConfigError, naming the file and the fix, for a file that is not a
    complete recording."""
    from rerun.chunk import RrdReader

    from app.recording.repair import check_recording

    check_recording(rrd)
    parts: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    try:
        with warnings.catch_warnings():  # a live or killed session's file has no footer: read it whole
            warnings.filterwarnings("ignore", message="RRD file has no footer")
            chunks = list(RrdReader(rrd).stream())
    except Exception as exc:  # a torn stream (killed session) or a damaged file
        raise ConfigError(f"{rrd} cannot be read ({type(exc).__name__}: {str(exc)[:200]}); if its session was "
                          f"killed, mend it first with: python main.py repair '{rrd}'") from None
    for chunk in chunks:
        batch = chunk.to_record_batch()
        names = batch.schema.names
        if TIMELINE not in names:
            continue
        times = None
        for name in names:
            path = chunk.entity_path if name == SCALARS else join(chunk.entity_path, name)
            if path is None or (paths is not None and path not in paths):
                continue
            if times is None:
                times = batch.column(TIMELINE).cast("int64").to_numpy(zero_copy_only=False) / 1e9
            present, values = _rows(batch.column(name))
            parts.setdefault(path, []).append((times[present], values))
    out = {}
    for path, found in parts.items():
        times = np.concatenate([t for t, _ in found])
        values = np.concatenate([v for _, v in found])
        order = np.argsort(times, kind="stable")
        out[path] = (times[order], values[order])
    return out

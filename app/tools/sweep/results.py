"""The sweep's results table: one row per ended run, in spec order, written as Parquet (pyarrow) and CSV.

Metric columns come from each run's metrics file through :func:`app.tools.report.load_sessions` (so limiter
time, tracking and latency are computed the way ``python main.py report`` computes them), plus the metrics
keys a sweep compares (sim time, real-time factor, end reason, peak contact force). Every column except
:data:`VOLATILE` (wall-clock measurements and the worker's name) is the same whichever backend ran the sweep.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from app.tools.report import load_sessions
from app.tools.sweep.runner import read_status, run_dir
from app.tools.sweep.spec import InputFile, SweepSpec, Value
from app.tools.sweep.task import METRICS

REPORT_KEYS = ("success", "completion_time_s", "tool_path_m", "collisions", "limiter_time_s", "tracking_cosine",
               "off_axis_ratio", "latency_ms")  # from report.load_sessions
METRIC_KEYS = ("sim_time_s", "real_time_factor", "end_reason", "peak_contact_force_N")  # straight from the file
VOLATILE = ("real_time_factor", "wall_s", "host")


def axis_value(value: Value | None) -> str | int | float | bool | None:
    """An axis cell: the value as the spec wrote it (input files by the path written)."""
    return (value.text or value.source.name) if isinstance(value, InputFile) else value


def _normalise(rows: list[dict[str, Any]], column: str) -> None:
    """One type per axis column (Parquet needs it): all-int stays int, numbers become float, else text."""
    values = [r[column] for r in rows if r[column] is not None]
    if all(isinstance(v, bool) for v in values) or all(type(v) is int for v in values):
        return
    number = all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)
    for r in rows:
        if r[column] is not None:
            r[column] = float(r[column]) if number else str(r[column])


def collect(spec: SweepSpec, out: Path) -> list[dict[str, Any]]:
    """The rows of every run of ``spec`` that has ended under ``out`` (runs not run yet are left out)."""
    rows = []
    for run in spec.runs:
        folder = run_dir(out, run)
        status = read_status(folder)
        if status is None:
            continue
        row: dict[str, Any] = {"run": run.key, "index": run.index, "status": "ok" if status["ok"] else "failed",
                               "error": status.get("error")}
        row.update({axis: axis_value(run.value(axis)) for axis in spec.axes})
        metrics_file = folder / METRICS
        metrics: dict[str, Any] = {}
        report_row: dict[str, Any] = {}
        if metrics_file.is_file():
            try:
                metrics = json.loads(metrics_file.read_text())
                report_row = load_sessions([metrics_file])[0].row
            except (json.JSONDecodeError, KeyError, ValueError):
                metrics, report_row = {}, {}
        row.update({k: report_row.get(k) for k in REPORT_KEYS})
        row.update({k: metrics.get(k) for k in METRIC_KEYS})
        row.update({"wall_s": status.get("wall_s"), "host": status.get("host"),
                    "run_dir": folder.relative_to(out).as_posix()})
        rows.append(row)
    for axis in spec.axes:
        _normalise(rows, axis)
    return rows


def write_table(rows: list[dict[str, Any]], out: Path, columns: list[str]) -> list[Path]:
    """``results.parquet`` and ``results.csv`` in ``out``, with ``columns`` in that order; returns their paths."""
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    table = pa.Table.from_pylist([{c: r.get(c) for c in columns} for r in rows]) if rows else pa.table(
        {c: pa.array([], pa.null()) for c in columns})
    pq.write_table(table, out / "results.parquet")
    pacsv.write_csv(table, out / "results.csv")
    return [out / "results.parquet", out / "results.csv"]


def columns(spec: SweepSpec) -> list[str]:
    """The table's columns in order: run identity, the axes, the metrics, then where and how long it ran."""
    return ["run", "index", "status", "error", *spec.axes, *REPORT_KEYS, "sim_time_s", "end_reason",
            "peak_contact_force_N", "real_time_factor", "wall_s", "host", "run_dir"]


def read_table(path: Path) -> list[dict[str, Any]]:
    """The rows of a ``results.parquet`` (for checks and notebooks)."""
    import pyarrow.parquet as pq

    return pq.read_table(path).to_pylist()

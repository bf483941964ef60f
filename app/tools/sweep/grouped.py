"""The sweep's grouped report: per axis value, the spread of completion time, tracking quality, limiter time
and the success rate, as Markdown tables (``report.md``) with one plot per axis (``axis_<flag>.png``).

Statistics are over the runs that ended normally (status ok); failed runs are counted and listed with their
errors. Completion time exists only for successful task runs, so its statistics are over those.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from app.tools.sweep.plots import PANELS, plot_axis
from app.tools.sweep.spec import SweepSpec

STATS: tuple[tuple[str, str], ...] = (  # (key, header) of one group's row
    ("value", "value"), ("runs", "runs"), ("failed", "failed"), ("success_rate", "success rate"),
    ("completion_mean_s", "completion mean [s]"), ("completion_median_s", "completion median [s]"),
    ("completion_iqr_s", "completion IQR [s]"), ("tracking_mean", "tracking mean cos"),
    ("tracking_median", "tracking median cos"), ("off_axis_mean", "off-axis ratio mean"),
    ("limiter_mean_s", "limiter time mean [s]"), ("limiter_median_s", "limiter time median [s]"),
)


def values(rows: list[dict[str, Any]], key: str) -> list[float]:
    """``key`` of the rows that have it, as floats."""
    return [float(r[key]) for r in rows if r.get(key) is not None]


def _mean(v: list[float]) -> float | None:
    return float(np.mean(v)) if v else None


def _median(v: list[float]) -> float | None:
    return float(np.median(v)) if v else None


def group_stats(rows: list[dict[str, Any]], axis: str) -> list[dict[str, Any]]:
    """One statistics row per value of ``axis`` (in the order the values first appear)."""
    out = []
    for value in dict.fromkeys(r.get(axis) for r in rows):
        runs = [r for r in rows if r.get(axis) == value]
        ok = [r for r in runs if r["status"] == "ok"]
        success = [bool(r["success"]) for r in ok if r.get("success") is not None]
        done = values(ok, "completion_time_s")
        out.append({
            "value": value, "runs": len(runs), "failed": len(runs) - len(ok),
            "success_rate": float(np.mean(success)) if success else None,
            "completion_mean_s": _mean(done), "completion_median_s": _median(done),
            "completion_iqr_s": float(np.subtract(*np.percentile(done, [75, 25]))) if done else None,
            "tracking_mean": _mean(values(ok, "tracking_cosine")),
            "tracking_median": _median(values(ok, "tracking_cosine")),
            "off_axis_mean": _mean(values(ok, "off_axis_ratio")),
            "limiter_mean_s": _mean(values(ok, "limiter_time_s")),
            "limiter_median_s": _median(values(ok, "limiter_time_s"))})
    return out


def cell(value: Any) -> str:
    """A Markdown cell ("-" for missing values)."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.4f}" if abs(value) < 10 else f"{value:.1f}"
    return str(value).replace("|", "\\|")


def label(value: Any) -> str:
    """An axis value as written in the spec ("-" when a run does not set it)."""
    return "-" if value is None else str(value)


def markdown(headers: list[str], rows: list[list[Any]]) -> str:
    """A GitHub Markdown table."""
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    return "\n".join(lines + ["| " + " | ".join(cell(v) for v in row) + " |" for row in rows])


def write_report(spec: SweepSpec, rows: list[dict[str, Any]], out: Path, counts: dict[str, int]) -> Path:
    """``report.md`` (and its plots) in ``out``; returns its path."""
    parts = [f"# Sweep: {spec.path.name}", "",
             f"{len(spec.runs)} runs in the spec, {len(rows)} ended ({sum(r['status'] == 'ok' for r in rows)} ok, "
             f"{sum(r['status'] != 'ok' for r in rows)} failed); this invocation ran {counts['ran']} and skipped "
             f"{counts['skipped']} finished before. Table: `results.parquet`, `results.csv`; runs: `runs/KEY/`."]
    for axis in spec.axes:
        stats = group_stats(rows, axis)
        ok = [r for r in rows if r["status"] == "ok"]
        panels = {key: [values([r for r in ok if r.get(axis) == s["value"]], key) for s in stats] for key, _ in PANELS}
        image = plot_axis(axis, [label(s["value"]) for s in stats], panels, [s["success_rate"] for s in stats],
                          len(rows), out)
        parts += ["", f"## By {axis}", "", markdown(
            [h for _, h in STATS], [[label(s["value"]), *(s[k] for k, _ in STATS[1:])] for s in stats]),
                  "", f"![{axis}]({image})"]
    failed = [r for r in rows if r["status"] != "ok"]
    if failed:
        parts += ["", "## Failed runs", "", markdown(["run", *spec.axes, "error"],
                                                     [[r["run"], *(label(r[a]) for a in spec.axes), r["error"]]
                                                      for r in failed])]
    parts += ["", "## All runs", "", markdown(
        ["run", *spec.axes, "status", "success", "completion [s]", "tracking cos", "limiter [s]", "end"],
        [[r["run"], *(label(r[a]) for a in spec.axes), r["status"], r["success"], r["completion_time_s"],
          r["tracking_cosine"], r["limiter_time_s"], r["end_reason"]] for r in rows])]
    path = out / "report.md"
    path.write_text("\n".join(parts) + "\n")
    return path

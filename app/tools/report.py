"""``python main.py report FILES... [--out DIR]``: compare sessions from their recordings and metrics files.

FILES are metrics JSON files (``--metrics-out``) and/or .rrd recordings; a recording and its metrics file
count as one session when they share a stem (``X.rrd`` with ``X.json``, ``X_metrics.json`` or
``X.metrics.json``). Writes into DIR (default ``report/``):

* ``report.md`` and ``report.html``: one row per session with the columns of :data:`COLUMNS` (the settled
  per-tick off-axis ratio and the speed ripple show when the arm, not the operator, limited the tracking);
* ``completion_by_interface.png`` and ``tracking_by_interface.png``: per-driver comparison;
* ``orientation_<session>.png`` for each recording: commanded against achieved angular velocity and the
  orientation they integrate to, per axis, over time (the seed's Illustrations 23 and 24).

Values missing from a metrics file are computed from the recording where it has them (tool path, limiter
time, tracking, aid time, latency) and shown as "-" otherwise. The ``aids`` column names the operator aids a
session ran with (docs/operator-aids.md), so runs with and without an aid compare side by side.
"""

from __future__ import annotations

import argparse
import html
import json
from pathlib import Path
from typing import Any

import numpy as np

from app.core.errors import ConfigError
from app.recording.read import read_series as recording_series
from app.tools.session_row import SessionRow

COLUMNS: tuple[tuple[str, str], ...] = (  # (key, header)
    ("session", "session"), ("driver", "driver"), ("world", "world"), ("resolver", "resolver"),
    ("controller", "controller"), ("actuators", "actuators"), ("success", "success"),
    ("completion_time_s", "completion time [s]"), ("tool_path_m", "tool path [m]"), ("collisions", "collisions"),
    ("limiter_time_s", "limiter time [s]"), ("tracking_cosine", "twist tracking (mean cos)"),
    ("off_axis_ratio", "off-axis ratio"), ("settled_off_axis_ratio", "off-axis per tick, settled"),
    ("speed_ripple", "speed ripple"), ("aids", "aids"), ("aid_time_s", "aid time [s]"),
    ("latency_ms", "input-to-valve latency [ms]"),
)
SERIES = ("/telemetry/command/twist", "/telemetry/tool/twist", "/telemetry/tool/pose",
          "/telemetry/resolver/limiter", "/telemetry/latency/input_to_valve_s", "/telemetry/command/enable",
          "/telemetry/aids/severity")


def read_series(rrd: Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The :data:`SERIES` of a recording of either layout: path -> (sim times [s] (T,), values (T, k))."""
    return recording_series(rrd, SERIES)


def _metrics_file(rrd: Path) -> Path | None:
    for candidate in (rrd.with_suffix(".json"), rrd.with_name(rrd.stem + "_metrics.json"),
                      rrd.with_name(rrd.stem + ".metrics.json")):
        if candidate.is_file():
            return candidate
    return None


def _row_from_metrics(m: dict[str, Any]) -> dict[str, Any]:
    track = m.get("twist_tracking") or {}
    latency = m.get("input_to_valve_latency_s") or {}
    dt = m["sim_time_s"] / m["control_ticks"] if m.get("control_ticks") else None
    limiter = sum((m.get("limiter_ticks") or {}).values()) * dt if dt else None
    aids = m.get("aids") or {}
    return {"driver": m.get("driver"), "world": m.get("world"), "resolver": m.get("resolver"),
            "controller": m.get("controller"), "actuators": m.get("actuators"), "success": m.get("success"),
            "completion_time_s": m.get("completion_time_s"), "tool_path_m": m.get("tool_path_m"),
            "collisions": m.get("collisions"), "limiter_time_s": limiter, "tracking_cosine": track.get("mean_cosine"),
            "off_axis_ratio": track.get("off_axis_ratio"),
            "settled_off_axis_ratio": track.get("settled_off_axis_ratio"), "speed_ripple": track.get("speed_ripple"),
            "latency_ms": 1e3 * latency["mean"] if latency.get("mean") is not None else None,
            "aids": "+".join(aids.get("enabled") or []) or "none" if "aids" in m else None,
            "aid_time_s": aids.get("any_acted_ticks", 0) * dt if dt and "aids" in m else None}


def _row_from_series(series: dict[str, tuple[np.ndarray, np.ndarray]]) -> dict[str, Any]:
    """Row values computable from the recording alone."""
    row: dict[str, Any] = {}
    if "/telemetry/tool/pose" in series:
        pos = series["/telemetry/tool/pose"][1][:, :3]
        row["tool_path_m"] = float(np.sum(np.linalg.norm(np.diff(pos, axis=0), axis=1)))
    if "/telemetry/resolver/limiter" in series:
        t, v = series["/telemetry/resolver/limiter"]
        row["limiter_time_s"] = float(np.sum(v[:, 0] > 0) * np.median(np.diff(t))) if t.size > 1 else 0.0
    if "/telemetry/command/twist" in series and "/telemetry/tool/twist" in series:
        c, a = series["/telemetry/command/twist"][1], series["/telemetry/tool/twist"][1]
        n = min(len(c), len(a))
        c, a = c[:n], a[:n]
        moving = (np.linalg.norm(c, axis=1) > 1e-9) & (np.linalg.norm(a, axis=1) > 1e-12)
        if np.any(moving):
            cos = np.sum(c[moving] * a[moving], axis=1) / np.linalg.norm(c[moving], axis=1) / np.linalg.norm(
                a[moving], axis=1)
            row["tracking_cosine"] = float(np.mean(cos))
    if "/telemetry/aids/severity" in series:
        t, v = series["/telemetry/aids/severity"]
        row["aid_time_s"] = float(np.sum(np.any(v > 0, axis=1)) * np.median(np.diff(t))) if t.size > 1 else 0.0
    if "/telemetry/latency/input_to_valve_s" in series and "/telemetry/command/enable" in series:
        lat, en = series["/telemetry/latency/input_to_valve_s"][1][:, 0], series["/telemetry/command/enable"][1][:, 0]
        n = min(len(lat), len(en))
        if np.any(en[:n] > 0):
            row["latency_ms"] = 1e3 * float(np.mean(lat[:n][en[:n] > 0]))
    return row


def _row_from_command_log(rrd: Path) -> dict[str, Any]:
    """Plugin names from the command log's header next to a recording without a metrics file."""
    from app.core.command_log import default_log_path

    log = default_log_path(rrd)
    if not log.is_file():
        return {}
    try:
        header = json.loads(log.read_bytes().split(b"\n", 1)[0])
    except (json.JSONDecodeError, UnicodeDecodeError):
        return {}  # not a command log: the row keeps "-" for the plugin names
    if not isinstance(header, dict):
        return {}
    row = {k: header.get(k) for k in ("driver", "world", "resolver", "actuators", "controller")}
    if row["actuators"] == "ideal":
        row["controller"] = None  # the ideal backend has no joint controller (as in the metrics file)
    return row


def _read_metrics(path: Path) -> dict[str, Any]:
    """A metrics JSON file, or a one-line error naming it."""
    try:
        data = json.loads(path.read_bytes())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path} is not a metrics JSON file ({type(exc).__name__}); pass the file "
                          "--metrics-out wrote") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path} is not a session metrics file (its JSON is not an object)")
    return data


def load_sessions(files: list[Path]) -> list[SessionRow]:
    """Group FILES into sessions (see module docstring), in the order given."""
    sessions: dict[Path, SessionRow] = {}
    for path in files:
        if not path.is_file():
            what = "is a folder" if path.is_dir() else "does not exist"
            raise ConfigError(f"{path} {what}; pass metrics files (--metrics-out) and/or .rrd recordings")
        if path.suffix == ".rrd":
            metrics = _metrics_file(path)
            key = metrics or path
            s = sessions.setdefault(key, SessionRow(path.stem))
            s.series = read_series(path)
            if metrics is not None and not s.row:
                s.row = _row_from_metrics(_read_metrics(metrics))
            elif not s.row:
                s.row = _row_from_command_log(path)
        elif path.suffix == ".json":
            s = sessions.setdefault(path, SessionRow(path.stem.removesuffix("_metrics").removesuffix(".metrics")))
            data = _read_metrics(path)
            if "driver" not in data or "sim_time_s" not in data:
                raise ConfigError(f"{path} is not a session metrics file (no driver / sim_time_s)")
            s.row = _row_from_metrics(data)
        else:
            raise ConfigError(f"{path}: expected a .json metrics file or a .rrd recording")
    out = list(sessions.values())
    for s in out:
        for key, value in _row_from_series(s.series).items():
            if s.row.get(key) is None:
                s.row[key] = value
        s.row["session"] = s.name
    return out


def _cell(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.4f}" if abs(value) < 10 else f"{value:.1f}"
    return str(value)


def markdown_table(sessions: list[SessionRow]) -> str:
    """The comparison table as GitHub Markdown."""
    lines = ["| " + " | ".join(h for _, h in COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    lines += ["| " + " | ".join(_cell(s.row.get(k)) for k, _ in COLUMNS) + " |" for s in sessions]
    return "\n".join(lines)


def html_page(sessions: list[SessionRow], images: list[str]) -> str:
    """A standalone HTML page: the table and the plots."""
    head = "".join(f"<th>{html.escape(h)}</th>" for _, h in COLUMNS)
    rows = "".join("<tr>" + "".join(f"<td>{html.escape(_cell(s.row.get(k)))}</td>" for k, _ in COLUMNS) + "</tr>"
                   for s in sessions)
    figs = "".join(f'<figure><img src="{html.escape(i)}" alt="{html.escape(i)}"><figcaption>{html.escape(i)}'
                   "</figcaption></figure>" for i in images)
    return ("<!doctype html><html><head><meta charset='utf-8'><title>Session comparison</title><style>"
            "body{font-family:sans-serif}table{border-collapse:collapse}td,th{border:1px solid #999;"
            "padding:3px 8px;text-align:right}img{max-width:100%}</style></head><body><h1>Session comparison</h1>"
            f"<table><tr>{head}</tr>{rows}</table>{figs}</body></html>\n")


def main(argv: list[str]) -> int:
    """Entry point of ``python main.py report``."""
    from app.tools.report_plots import plot_by_interface, plot_orientation

    p = argparse.ArgumentParser(prog="python main.py report", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("files", type=Path, nargs="+", help="metrics JSON files and/or .rrd recordings")
    p.add_argument("--out", type=Path, default=Path("report"), help="output folder (default report/)")
    args = p.parse_args(argv)
    if args.out.exists() and not args.out.is_dir():
        raise ConfigError(f"--out {args.out} is a file; pass a folder for the report (it is created if missing)")
    sessions = load_sessions(args.files)
    args.out.mkdir(parents=True, exist_ok=True)
    images = plot_by_interface(sessions, args.out)
    images += [plot_orientation(s, args.out) for s in sessions if "/telemetry/command/twist" in s.series]
    table = markdown_table(sessions)
    body = "\n".join(f"![{i}]({i})" for i in images)
    (args.out / "report.md").write_text(f"# Session comparison\n\n{table}\n\n{body}\n")
    (args.out / "report.html").write_text(html_page(sessions, images))
    print(table)
    print(f"report: {args.out / 'report.md'}, {args.out / 'report.html'} and {len(images)} plots")
    return 0

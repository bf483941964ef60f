"""``python main.py bench tracking``: issue 14's goal table per hydraulic controller, and the ringing diagnosis.

For each ``--controllers`` name (default: damped and rate): per-tick off-axis ratio and speed ripple of
single-axis twists at ``--poses`` poses (settled 0.5 s after each command change), the stop-step overshoot and
settling, the drift at rest over 2 s, the flow-sharing cosine with the pump cut to ``--pump-lpm`` L/min, and
the scripted pin_place demo's off-axis ratio. ``--diagnose`` reruns the rate controller with one suspect
removed at a time (perfect encoders, no amplifier ramp, the simple model without an oil column, ten times
stiffer oil) to find what makes it ring; ``--plots DIR`` writes tracking_ringing.png and tracking_cause.png.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from app.tools.bench.hydraulic_tracking import open_session, rest_drift, saturated_cosine, single_axis, stop_step

SUSPECTS = {  # what the --diagnose runs take away from the rate controller's default arm
    "default (rate)": "",
    "perfect encoders": "[encoders]\nbits = 24\nzero_tick = 8388608\njitter_lsb_std = 0.0\n",
    "no valve ramp": "[valve]\nramp_time_s = 0.0\n",
    "10x stiffer oil": "[fluid]\nbulk_modulus_pa = 7.0e9\n",
    "simple model (no oil column)": "model = \"simple\"\n",
}


def _config(tmp: Path, name: str, text: str) -> Path | None:
    if not text:
        return None
    path = tmp / f"{abs(hash(name))}.toml"
    path.write_text(text)
    return path


def goals(controller: str, poses: int, pump_lpm: float, tmp: Path) -> dict[str, Any]:
    """The goal-table figures of one controller."""
    with open_session(controller) as s:
        axis = single_axis(s, poses)
        overshoot, settle = stop_step(s, poses=min(poses, 3))
        drift, joint_move = rest_drift(s)
    pump = _config(tmp, f"pump{pump_lpm}", f"[supply]\npump_max_flow_m3ps = {pump_lpm / 6e4}\n")
    with open_session(controller, pump, max_linear_mps=1.0, max_angular_radps=1.0) as s:
        cosine, least_share, kinds = saturated_cosine(s)
    return {"off_axis": axis.off_axis, "ripple": axis.ripple, "worst_command_off_axis": max(axis.per_command_off_axis),
            "stop_overshoot": overshoot, "stop_settle_s": settle, "rest_drift_m": drift,
            "rest_joint_move_rad": joint_move, "saturated_cosine": cosine, "least_share": least_share,
            "pump_saturated_event": "pump_saturated" in kinds, "pin_place_off_axis": pin_place(controller)}


def pin_place(controller: str) -> float | None:
    """The scripted pin_place demo's off_axis_ratio (metrics), headless."""
    from app.core.config import SessionConfig
    from app.session.loop import Session

    cfg = SessionConfig(world="pin_place", actuators="hydraulic", controller=controller, duration_s=60.0)
    with Session(cfg) as session:
        return session.run()["twist_tracking"]["off_axis_ratio"]


def diagnose(poses: int, tmp: Path) -> tuple[dict[str, dict[str, float]], dict[str, list[np.ndarray]]]:
    """Off-axis and ripple of the rate controller with each suspect removed; traces for the plot."""
    out, traces = {}, {}
    for name, text in SUSPECTS.items():
        with open_session("rate", _config(tmp, name, text)) as s:
            res = single_axis(s, poses, keep=name == "default (rate)")
        out[name] = {"off_axis": res.off_axis, "ripple": res.ripple}
        if res.traces:
            traces["rate"] = res.traces
    with open_session("damped") as s:
        traces["damped"] = single_axis(s, 1, keep=True).traces
    return out, traces


def main(argv: list[str]) -> int:
    """Run the benchmark and print a Markdown table."""
    p = argparse.ArgumentParser(prog="python main.py bench tracking", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--controllers", nargs="+", default=["damped", "rate"], help="hydraulic controllers to measure")
    p.add_argument("--poses", type=int, default=10, help="random poses of the single-axis runs (default 10)")
    p.add_argument("--pump-lpm", type=float, default=15.0, help="pump flow of the saturation case [L/min]")
    p.add_argument("--diagnose", action="store_true", help="also rerun rate without each suspect of the ringing")
    p.add_argument("--plots", type=Path, default=None, metavar="DIR", help="write the PNG plots into DIR")
    p.add_argument("--json", type=Path, default=None, metavar="FILE", help="write the results as JSON")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        results: dict[str, Any] = {c: goals(c, args.poses, args.pump_lpm, Path(tmp)) for c in args.controllers}
        traces = None
        if args.diagnose:
            results["diagnosis"], traces = diagnose(min(args.poses, 3), Path(tmp))
    print(summary(results))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=1) + "\n")
    if args.plots is not None and traces is not None:
        from app.tools.bench.hydraulic_plots import write_tracking_plots

        for path in write_tracking_plots(results["diagnosis"], traces, args.plots):
            print(f"wrote {path}")
    return 0


def summary(results: dict[str, Any]) -> str:
    """The goal table as Markdown."""
    rows = (("per-tick off-axis, settled (goal <= 3 %)", "off_axis", "{:.2%}"),
            ("speed ripple (goal <= 2 %)", "ripple", "{:.2%}"),
            ("worst single command off-axis", "worst_command_off_axis", "{:.2%}"),
            ("stop: overshoot past the rest point (goal <= 5 %)", "stop_overshoot", "{:.1%}"),
            ("stop: settling to 1 mm [s] (goal <= 0.3)", "stop_settle_s", "{:.2f}"),
            ("rest: drift in 2 s [mm] (goal < 0.2)", "rest_drift_m", "{:.3f}"),
            ("pump saturated: cosine (goal >= 0.999)", "saturated_cosine", "{:.4f}"),
            ("pump saturated: least flow-sharing factor", "least_share", "{:.2f}"),
            ("pin_place demo off-axis ratio (goal <= 5 %)", "pin_place_off_axis", "{:.2%}"))
    names = [c for c in results if c != "diagnosis"]
    lines = ["| figure | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for label, key, fmt in rows:
        scale = 1e3 if key == "rest_drift_m" else 1.0
        lines.append(f"| {label} | " + " | ".join(
            "-" if results[c][key] is None else fmt.format(results[c][key] * scale) for c in names) + " |")
    if "diagnosis" in results:
        lines += ["", "| rate controller, suspect removed | off-axis | ripple |", "|---|---|---|"]
        lines += [f"| {k} | {v['off_axis']:.2%} | {v['ripple']:.2%} |" for k, v in results["diagnosis"].items()]
    return "\n".join(lines)

"""``python main.py bench hydraulics``: reproduce the seed's Appendix B, and the hydraulic loop's real-time factor.

- b1: a mass lifted by a cylinder (A = 0.002 m^2, P_s = 105 bar, capacity 2142 kg), step spool, for the
  simple, pressure and full models at 500, 1000, 2000 and 3000 kg, over 2 s (x positive upward).
- b2, b3: step responses of the cylinder-driven joint (a = 0.2, b = 0.4, d = 0.3 m, stroke 0.3 m) and of
  the motor-driven joint (4:1).
- b4: position control of the cylinder joint: the seed's PID tuning procedure, PID gain variations, the
  tuned PID and a low-gain P loop from 10 Hz to 10 kHz, state feedback, sliding mode (phase plane),
  bang-bang against sampling rate.
- rtf: the scripted demo in the empty world, headless with recording, ideal vs hydraulic actuators.
Every rig parameter is in app/actuation/hydraulics/defaults.toml ([bench] tables).
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from app.actuation.hydraulics import load_config
from app.core.config import SessionConfig
from app.tools.bench.hydraulic_rig import GRAVITY_MPS2, JointRig, Trace, bench_spec, lifted_mass, mass_on_link
from app.tools.bench.hydraulic_tuning import step_runs, tune_pid

MODELS = ("simple", "pressure", "full")
SAMPLE_LOW_GAIN_P = 2.0  # [1/s] the low-gain P-only loop of B.4.1.4
BANG_SLOPE_PER_S = 10.0  # [1/s] switching line of the bang-bang study (full drive, no deadband)
PLOT_POINTS = 600


def _series(trace: Trace, i: int, **columns: str) -> dict[str, list[float]]:
    every = max(1, len(trace.t_s) // PLOT_POINTS)
    out = {"t_s": np.round(trace.t_s[::every], 5).tolist()}
    for key, attr in columns.items():
        out[key] = np.round(getattr(trace, attr)[::every, i], 6).tolist()
    return out


def b1(config: dict[str, Any]) -> tuple[dict[str, Any], float]:
    """Stroke and speed of the lifted masses per model; also the static capacity P_s A / g [kg]."""
    case = config["bench"]["b1"]
    spec, loads = bench_spec(config, "b1"), np.asarray(case["loads_kg"], dtype=float)
    out: dict[str, Any] = {}
    for model in MODELS:
        rig = JointRig(spec, model, len(loads), loads, lifted_mass(loads))
        trace = rig.run(0.0, case["duration_s"], config["bench"]["dt_s"], spool=case["spool"])
        out[model] = {f"{m:g}": _series(trace, i, x_m="x", v_mps="v") for i, m in enumerate(loads)}
    return out, spec.supply_pressure_pa * spec.displacement / GRAVITY_MPS2


def b2_b3(config: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Step responses of the cylinder-driven joint (b2) and of the motor-driven joint (b3)."""
    bench, dt = config["bench"], config["bench"]["dt_s"]
    spec2, case2 = bench_spec(config, "b2"), bench["b2"]
    link = spec2.linkage.b_m
    rig2 = JointRig(spec2, "full", 1, case2["mass_kg"] * link * link, mass_on_link(case2["mass_kg"], link))
    t2 = rig2.run(rig2.stops[0], case2["duration_s"], dt, spool=case2["spool"])
    spec3, case3 = bench_spec(config, "b3"), bench["b3"]
    rig3 = JointRig(spec3, "full", 1, case3["inertia_kg_m2"], lambda q: np.zeros_like(q), case3["friction_n_m"])
    t3 = rig3.run(0.0, case3["duration_s"], dt, spool=case3["spool"])
    return (_series(t2, 0, q_rad="q", qd_radps="qd", x_m="x", v_mps="v"),
            _series(t3, 0, q_rad="q", qd_radps="qd", motor_rad="x", motor_radps="v"))


def _runs(config: dict[str, Any], controller: str, gains: dict[str, Any], hz: float, labels: list[str],
          phase: bool = False) -> dict[str, Any]:
    trace, metrics = step_runs(config, controller, gains, hz, len(labels))
    target = config["bench"]["b4"]["target_rad"]
    out = {}
    for i, label in enumerate(labels):
        series = _series(trace, i, q_rad="q", qd_radps="qd")
        if phase:
            series["e_rad"] = [q - target for q in series["q_rad"]]
        out[label] = series | {"metrics": vars(metrics[i])}
    return out


def b4(config: dict[str, Any]) -> dict[str, Any]:
    """The B.4 control studies on the cylinder joint."""
    tuning = tune_pid(config)
    kp, ki, kd = tuning.kp_per_s, tuning.ki_per_s2, tuning.kd
    rates = [float(hz) for hz in config["bench"]["b4"]["sample_hz"]]
    fast = max(rates)
    pid = {"feedforward": False}
    variants = {f"P{p:.3g}": (p, 0.0, 0.0) for p in (kp / 2.5, kp, kp * 2.0)}
    variants |= {f"P{kp:.3g} I{i:.3g}": (kp, i, 0.0) for i in (kp * 0.01, kp * 0.3)}
    variants |= {f"P{kp:.3g} D{d:.3g}": (kp, ki, d) for d in (kd / 10, kd, kd * 4)}
    gains = {"kp_per_s": [v[0] for v in variants.values()], "ki_per_s2": [v[1] for v in variants.values()],
             "kd": [v[2] for v in variants.values()]}
    sampling = {}
    for hz in rates:
        runs = _runs(config, "pid", pid | {"kp_per_s": [kp, SAMPLE_LOW_GAIN_P], "ki_per_s2": [ki, 0.0],
                                           "kd": [kd, 0.0]}, hz, ["tuned_pid", "low_gain_p"])
        sampling[f"{hz:g}"] = runs
    bang = {f"{hz:g}": _runs(config, "bang_bang", {"slope_per_s": BANG_SLOPE_PER_S, "drive": 1.0}, hz,
                             ["bang_bang"])["bang_bang"] for hz in rates}
    return {
        "tuning": vars(tuning),
        "pid_gains": _runs(config, "pid", pid | gains, fast, list(variants)),
        "sampling": sampling,
        "state_feedback": _runs(config, "state_feedback", {"k_position_per_s": [kp, kp], "k_velocity": [0.0, kd]},
                                fast, [f"k1={kp:.3g} k2=0", f"k1={kp:.3g} k2={kd:.3g}"]),
        "sliding_mode": _runs(config, "sliding_mode", {"slope_per_s": [1.0, 10.0], "gain_inside_per_s": 5.0,
                                                       "gain_outside_per_s": -5.0}, fast, ["C=1", "C=10"],
                              phase=True),
        "bang_bang_sampling": bang,
    }


def loop_rtf(duration_s: float, repeats: int, control_hz: list[float]) -> dict[str, float]:
    """Median real-time factor of the scripted demo (empty world, recording on) per actuator backend."""
    from app.session.loop import Session  # the loop is only needed here

    cases = {"ideal": ("ideal", 1000.0)} | {f"hydraulic_{hz:g}Hz": ("hydraulic", hz) for hz in control_hz}
    rtfs: dict[str, list[float]] = {name: [] for name in cases}
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(repeats):  # interleaved, so machine load affects every backend alike
            for name, (backend, hz) in cases.items():
                cfg = SessionConfig(actuators=backend, control_hz=hz, duration_s=duration_s,
                                    record_path=Path(tmp) / f"{name}{rep}.rrd")
                with Session(cfg) as session:
                    rtfs[name].append(session.run()["real_time_factor"])
    return {name: float(np.median(values)) for name, values in rtfs.items()}


def main(argv: list[str]) -> int:
    """Run the benchmark; prints a summary and writes ``--json`` / ``--plots`` when given."""
    parser = argparse.ArgumentParser(prog="python main.py bench hydraulics", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--plots", type=Path, default=None, metavar="DIR", help="write PNG plots into DIR")
    parser.add_argument("--json", type=Path, default=None, metavar="FILE", help="write the results as JSON")
    parser.add_argument("--config", type=Path, default=None, metavar="TOML", help="hydraulics config override")
    parser.add_argument("--rtf-seconds", type=float, default=20.0, help="simulated seconds per RTF session")
    parser.add_argument("--rtf-repeats", type=int, default=3, help="RTF sessions per backend (median)")
    parser.add_argument("--control-hz", type=float, nargs="+", default=[1000.0, 200.0],
                        help="hydraulic controller rates [Hz] to time (default 1000 200)")
    parser.add_argument("--no-rtf", action="store_true", help="skip the real-time-factor sessions")
    args = parser.parse_args(argv)
    config = load_config(args.config)
    b1_out, capacity = b1(config)
    b2_out, b3_out = b2_b3(config)
    results: dict[str, Any] = {"static_capacity_kg": capacity, "b1": b1_out, "b2": b2_out, "b3": b3_out,
                               "b4": b4(config)}
    if not args.no_rtf:
        results["rtf"] = loop_rtf(args.rtf_seconds, args.rtf_repeats, args.control_hz)
    print(summary(results))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results) + "\n")
    if args.plots is not None:
        from app.tools.bench.hydraulic_plots import write_plots

        for path in write_plots(results, args.plots):
            print(f"wrote {path}")
    return 0


def summary(results: dict[str, Any]) -> str:
    """A Markdown summary of the headline numbers."""
    lines = [f"static capacity: {results['static_capacity_kg']:.0f} kg", "",
             "| b1 stroke at 2 s [m] | " + " | ".join(f"{m} kg" for m in results["b1"]["full"]) + " |",
             "|---|" + "---|" * len(results["b1"]["full"])]
    for model, runs in results["b1"].items():
        lines.append(f"| {model} | " + " | ".join(f"{r['x_m'][-1]:.3f}" for r in runs.values()) + " |")
    tuning = results["b4"]["tuning"]
    lines += ["", f"b4 tuned PID: P = {tuning['kp_per_s']:.3g} 1/s, I = {tuning['ki_per_s2']:.3g} 1/s^2, "
              f"D = {tuning['kd']:.3g}", "", "| sample [Hz] | tuned PID: overshoot, swings, last-second RMS [rad] | "
              f"P = {SAMPLE_LOW_GAIN_P:g} 1/s: overshoot, swings | bang-bang: last-second RMS [rad] |",
              "|---|---|---|---|"]
    for hz, runs in results["b4"]["sampling"].items():
        pid, low = runs["tuned_pid"]["metrics"], runs["low_gain_p"]["metrics"]
        bang = results["b4"]["bang_bang_sampling"][hz]["metrics"]["tail_rms_rad"]
        lines.append(f"| {hz} | {pid['overshoot']:.1%}, {pid['crossings']}, {pid['tail_rms_rad']:.4f} | "
                     f"{low['overshoot']:.1%}, {low['crossings']} | {bang:.4f} |")
    if "rtf" in results:
        lines += ["", "| backend | real-time factor |", "|---|---|"]
        lines += [f"| {name} | {value:.1f} |" for name, value in results["rtf"].items()]
    return "\n".join(lines)

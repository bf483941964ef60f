"""``python main.py bench core``: the loop's real-time factor beside its physics-only ceiling, per-section tick
times, and the seed resolver's solve time against pinv.

1. Recorded headless scripted sessions (``--cases``: ``empty`` with ideal actuators, ``pin_place`` with hydraulic
   actuators, ``hoist_chain simple`` and ``hoist_chain collision`` with ideal actuators), each repeated
   ``--repeats`` times up to ``--duration`` simulated seconds. For each: the loop's real-time factor (simulated /
   wall time; the CPU column divides by the process's CPU time, which other load does not inflate), the
   physics-only ceiling measured in the same run (simulated time / the wall time spent inside ``stepSimulation``
   alone: the same bodies, contacts and steps with no loop work), their ratio (goal >= 0.6),
   the mean time of every loop section per tick [us] (the recorder's ``record`` section, what the loop pays:
   goal <= 100 us), the recording's size once compacted as the command line leaves it: MB per simulated minute
   (goal <= 4 without cameras) beside the fixed part every recording holds (arm meshes, world, layout; a
   one-tick session's size), and the recorder process's own CPU time per tick (on the other core).
   ``--recorders process,loop`` also runs every case with the Recorder in the loop (``--record-in-loop``).
2. The seed resolver and numpy's pinv on the same ``--samples`` random Jacobians and twists of
   urdf/hmm_arm.urdf, interleaved in one run: median and p99 solve time [us] and their ratio.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from app.control.resolvers import ResolverInput, make_resolver
from app.core.config import RecordingConfig, SessionConfig
from app.core.errors import ConfigError
from app.recording.repair import compact
from app.robot.robot_model import RobotModel
from app.session.loop import Session
from worlds.hoist_chain import ChainConfig

# label -> (world, actuators, world settings, goal real-time factor with recording on)
CASES: dict[str, tuple[str, str, ChainConfig | None, float]] = {
    "empty": ("empty", "ideal", None, 20.0),
    "pin_place": ("pin_place", "hydraulic", None, 10.0),
    "hoist_chain simple": ("hoist_chain", "ideal", ChainConfig(model="simple"), 10.0),
    "hoist_chain collision": ("hoist_chain", "ideal", ChainConfig(model="collision"), 2.0),
}
CEILING_GOAL = 0.6  # loop real-time factor / physics-only ceiling
RECORD_GOAL_US = 100.0  # recorder cost per tick
SIZE_GOAL_MB = 4.0  # [MB/min] the compacted recording without cameras


class StepClock:
    """Wraps a Sim's ``step`` and adds up the wall time [s] spent in it (the physics-only cost of a run)."""

    def __init__(self, step: Callable[[], None]) -> None:
        self._step = step
        self.total_s = 0.0
        self.steps = 0

    def __call__(self) -> None:
        t0 = time.perf_counter()
        self._step()
        self.total_s += time.perf_counter() - t0
        self.steps += 1


def run_case(label: str, duration_s: float, record_path: Path, physics_hz: float = 1000.0,
             in_loop: bool = False) -> dict[str, float]:
    """One recorded session of case ``label``: real-time factor, physics-only ceiling, section times [us]
    (``in_loop``: the Recorder in the loop's process instead of a recorder process)."""
    world, actuators, world_config, goal = CASES[label]
    cfg = SessionConfig(world=world, actuators=actuators, duration_s=duration_s, record_path=record_path,
                        world_config=world_config, physics_hz=physics_hz, recording=RecordingConfig(in_loop=in_loop))
    with Session(cfg) as session:
        recorder = getattr(session.sink, "recorder", None)
        clock = StepClock(session.sim.step)
        session.sim.step = clock  # type: ignore[method-assign]
        cpu0 = time.process_time()
        metrics = session.run()
        cpu_s = time.process_time() - cpu0
    summary = getattr(recorder, "summary", {})  # a recorder process's own CPU time and ticks
    recorder_us = 1e6 * summary["cpu_s"] / summary["ticks"] if summary.get("ticks") else float("nan")
    sim_s = metrics["sim_time_s"]
    live_mb = record_path.stat().st_size / 1e6
    compact(record_path)  # as a session run from the command line ends
    ceiling = sim_s / clock.total_s if clock.total_s > 0 else float("nan")
    return {"sim_time_s": sim_s, "real_time_factor": metrics["real_time_factor"],
            "cpu_real_time_factor": sim_s / cpu_s if cpu_s > 0 else float("nan"), "ceiling_rtf": ceiling,
            "rtf_over_ceiling": metrics["real_time_factor"] / ceiling, "step_us": 1e6 * clock.total_s / clock.steps,
            "mb": record_path.stat().st_size / 1e6, "live_mb_per_min": live_mb * 60 / sim_s, "goal": goal,
            "recorder_process_us": recorder_us,
            **{f"tick_{k}": v for k, v in metrics["timing_us"].items()}}


def loop_cases(labels: list[str], repeats: int, duration_s: float, physics_hz: float = 1000.0,
               recorders: tuple[str, ...] = ("process",)) -> dict[str, dict[str, float]]:
    """Every case ``repeats`` times with each of ``recorders`` (``process``: the default recorder process;
    ``loop``: ``--record-in-loop``, labelled "<case> [in loop]"); per case the run with the median real-time
    factor."""
    out: dict[str, dict[str, float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label in labels:
            for where in recorders:
                in_loop = where == "loop"
                runs = [run_case(label, duration_s, Path(tmp) / f"bench{i}.rrd", physics_hz, in_loop)
                        for i in range(max(1, repeats))]
                row = out[f"{label} [in loop]" if in_loop else label] = runs[
                    int(np.argsort([r["real_time_factor"] for r in runs])[len(runs) // 2])]
                # the size of a recording with one tick: the arm, the world, the layout (a constant, not a rate)
                fixed = run_case(label, 0.01, Path(tmp) / "fixed.rrd", physics_hz, in_loop)
                row["fixed_mb"] = fixed["mb"]
                row["mb_per_min"] = (row["mb"] - fixed["mb"]) * 60 / row["sim_time_s"]
    return out


def _solve_times(samples: int, seed: int) -> dict[str, float]:
    model = RobotModel(SessionConfig().urdf, "tool")
    rng = np.random.default_rng(seed)
    resolver = make_resolver("seed")
    seed_ns, pinv_ns = [], []
    for _ in range(samples):
        q = model.random_q(rng)
        jac = model.jacobian(q)
        dx = rng.normal(size=6) * 0.1
        problem = ResolverInput(jac, dx, q, model.lower, model.upper, model.velocity_limit, 0.01)
        t0 = time.perf_counter_ns()
        resolver.solve(problem)
        t1 = time.perf_counter_ns()
        np.linalg.pinv(jac) @ dx
        t2 = time.perf_counter_ns()
        seed_ns.append(t1 - t0)
        pinv_ns.append(t2 - t1)
    s, p = np.asarray(seed_ns) / 1e3, np.asarray(pinv_ns) / 1e3
    return {"seed_us_median": float(np.median(s)), "seed_us_p99": float(np.percentile(s, 99)),
            "pinv_us_median": float(np.median(p)), "pinv_us_p99": float(np.percentile(p, 99)),
            "seed_vs_pinv_median": float(np.median(s) / np.median(p)),
            "seed_vs_pinv_p99": float(np.percentile(s, 99) / np.percentile(p, 99))}


def _print_cases(results: dict[str, dict[str, float]]) -> None:
    print("| case | simulated [s] | loop RTF | CPU RTF | goal | physics-only ceiling | loop / ceiling (goal >= "
          f"{CEILING_GOAL:g}) | step [us] | recording [MB/min] (goal <= {SIZE_GOAL_MB:g}) + fixed [MB] | "
          "recorder process CPU [us/tick] |\n|---|---|---|---|---|---|---|---|---|---|")
    for label, r in results.items():
        print(f"| {label} | {r['sim_time_s']:.1f} | {r['real_time_factor']:.2f}x | {r['cpu_real_time_factor']:.2f}x | "
              f">= {r['goal']:g}x | {r['ceiling_rtf']:.2f}x | {r['rtf_over_ceiling']:.2f} | {r['step_us']:.1f} | "
              f"{r['mb_per_min']:.2f} + {r['fixed_mb']:.2f} | {r['recorder_process_us']:.0f} |")
    sections = [k for k in next(iter(results.values())) if k.startswith("tick_") and k.endswith("_us")]
    print(f"\nper tick [us] (record goal <= {RECORD_GOAL_US:g})\n\n| case | "
          + " | ".join(k[5:-3] for k in sections) + " |\n|---|" + "---|" * len(sections))
    for label, r in results.items():
        print(f"| {label} | " + " | ".join(f"{r[k]:.0f}" for k in sections) + " |")


def main(argv: list[str]) -> int:
    """Run the benchmark; prints Markdown tables and optionally writes ``--json``."""
    parser = argparse.ArgumentParser(prog="python main.py bench core", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cases", default=",".join(CASES),
                        help=f"comma-separated loop cases (default all: {', '.join(CASES)}; '' for none)")
    parser.add_argument("--repeats", type=int, default=1, help="sessions per case; the median is kept (default 1)")
    parser.add_argument("--duration", type=float, default=20.0, metavar="S",
                        help="simulated seconds per session at most (default 20)")
    parser.add_argument("--physics-hz", type=float, default=1000.0, metavar="HZ",
                        help="physics rate of the loop cases [Hz] (default 1000; 500: half the steps)")
    parser.add_argument("--recorders", default="process",
                        help="where the recording is written, comma-separated: process (the default recorder "
                             "process), loop (--record-in-loop); 'process,loop' compares them in one run")
    parser.add_argument("--samples", type=int, default=5000, help="Jacobians to solve (default 5000)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", type=Path, default=None, help="write the results as JSON")
    args = parser.parse_args(argv)
    labels = [s.strip() for s in args.cases.split(",") if s.strip()]
    unknown = [s for s in labels if s not in CASES]
    if unknown:
        raise ConfigError(f"--cases {','.join(unknown)}: unknown; choose from {', '.join(CASES)}")
    if args.samples < 0 or args.repeats < 1 or not 0 < args.duration < float("inf"):
        raise ConfigError("--samples must be >= 0 (0 skips the resolver timing), --repeats >= 1 and --duration a "
                          "positive number of seconds")
    recorders = tuple(s.strip() for s in args.recorders.split(",") if s.strip())
    if not recorders or set(recorders) - {"process", "loop"}:
        raise ConfigError(f"--recorders {args.recorders}: choose from process, loop (comma-separated)")
    cases = loop_cases(labels, args.repeats, args.duration, args.physics_hz, recorders)
    solve = _solve_times(args.samples, args.seed) if args.samples else {}
    if cases:
        _print_cases(cases)
    if solve:
        print("\n| resolver metric | value |\n|---|---|")
        for key, value in solve.items():
            print(f"| {key} | {value:.3f} |")
    if args.json is not None:
        args.json.write_text(json.dumps({"cases": cases, "solve": solve}, indent=2) + "\n")
    return 0

"""``python main.py bench core``: loop real-time factor and the seed resolver's solve time against pinv.

1. The empty-world scripted session (ideal actuators) headless with recording, repeated
   ``--repeats`` times: real-time factor (simulated / wall time) and per-section tick times.
2. The seed resolver and numpy's pinv on the same ``--samples`` random Jacobians and twists of
   urdf/hmm_arm.urdf, interleaved in one run: median and p99 solve time [us] and their ratio.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from app.control.resolvers import ResolverInput, make_resolver
from app.core.config import SessionConfig
from app.robot.robot_model import RobotModel
from app.session.loop import Session


def _loop_rtf(repeats: int) -> dict[str, float]:
    rtfs, timing = [], {}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeats):
            cfg = SessionConfig(actuators="ideal", duration_s=60.0, record_path=Path(tmp) / f"bench{i}.rrd")
            with Session(cfg) as session:
                metrics = session.run()
            rtfs.append(metrics["real_time_factor"])
            timing = metrics["timing_us"]
    return {"real_time_factor_median": float(np.median(rtfs)), "real_time_factor_min": float(np.min(rtfs)),
            "sim_time_s": metrics["sim_time_s"], **{f"tick_{k}": v for k, v in timing.items()}}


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


def main(argv: list[str]) -> int:
    """Run the benchmark; prints a Markdown table and optionally writes ``--json``."""
    parser = argparse.ArgumentParser(prog="python main.py bench core", description=__doc__)
    parser.add_argument("--repeats", type=int, default=3, help="demo sessions to time (default 3)")
    parser.add_argument("--samples", type=int, default=5000, help="Jacobians to solve (default 5000)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", type=Path, default=None, help="write the results as JSON")
    args = parser.parse_args(argv)
    results = {**_loop_rtf(args.repeats), **_solve_times(args.samples, args.seed)}
    print("| metric | value |\n|---|---|")
    for key, value in results.items():
        print(f"| {key} | {value:.3f} |")
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=2) + "\n")
    return 0

"""``python main.py bench worlds``: real-time factor of the task worlds, headless, with recording.

Each case is the README's scripted run of its world (default speeds, seed resolver) from start to the world's
own success (or ``--duration``), recorded to a temporary .rrd like ``--record`` does:

- ``empty``: the empty world's tour (reference: the cost of the arm, loop and recording alone);
- ``pin_place``: with hydraulic actuators (the table says which);
- ``hoist_chain simple`` and ``hoist_chain collision``: the two chain models, ideal actuators.

Real-time factor = simulated time / wall time (goals: pin_place >= 10, simple >= 10, collision >= 1); the CPU
column divides by process CPU time instead, which other load on the machine does not inflate.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from app.core.config import SessionConfig
from app.session.loop import Session
from worlds.hoist_chain import ChainConfig

GOALS = {"empty": None, "pin_place": 10.0, "hoist_chain simple": 10.0, "hoist_chain collision": 1.0}


def cases() -> list[tuple[str, str, str, ChainConfig | None]]:
    """(label, world, actuators, world settings) of every benchmark case."""
    return [("empty", "empty", "ideal", None), ("pin_place", "pin_place", "hydraulic", None),
            ("hoist_chain simple", "hoist_chain", "ideal", ChainConfig(model="simple")),
            ("hoist_chain collision", "hoist_chain", "ideal", ChainConfig(model="collision"))]


def run_case(world: str, actuators: str, world_config: ChainConfig | None, resolver: str, duration_s: float,
             record_dir: Path) -> dict[str, float | str | bool]:
    """One recorded headless session; its real-time factors and task outcome."""
    model = "default" if world_config is None else world_config.model
    cfg = SessionConfig(world=world, actuators=actuators, resolver=resolver, duration_s=duration_s,
                        record_path=record_dir / f"{world}-{model}.rrd", world_config=world_config)
    cpu0 = time.process_time()
    with Session(cfg) as session:
        m = session.run()
    cpu = time.process_time() - cpu0
    return {"actuators": actuators, "end_reason": m["end_reason"], "success": m["success"],
            "sim_time_s": m["sim_time_s"], "wall_time_s": m["wall_time_s"], "real_time_factor": m["real_time_factor"],
            "cpu_real_time_factor": m["sim_time_s"] / cpu if cpu > 0 else float("nan"),
            "physics_us_per_tick": m["timing_us"]["physics_us"]}


def main(argv: list[str]) -> int:
    """Run the benchmark; prints a Markdown table and optionally writes ``--json``."""
    parser = argparse.ArgumentParser(prog="python main.py bench worlds", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=1, help="sessions per case; the median is reported")
    parser.add_argument("--resolver", default="seed", help="redundancy resolver (default seed)")
    parser.add_argument("--duration", type=float, default=90.0, metavar="S", help="cap per session [s]")
    parser.add_argument("--only", default=None, metavar="LABEL", help="run one case (e.g. 'pin_place')")
    parser.add_argument("--json", type=Path, default=None, help="write the results as JSON")
    args = parser.parse_args(argv)
    results: dict[str, dict[str, float | str | bool]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label, world, actuators, world_config in cases():
            if args.only is not None and label != args.only:
                continue
            runs = [run_case(world, actuators, world_config, args.resolver, args.duration, Path(tmp))
                    for _ in range(max(1, args.repeats))]
            best = runs[int(np.argsort([r["real_time_factor"] for r in runs])[len(runs) // 2])]
            results[label] = {**best, "goal_rtf": GOALS[label]}
    print("| world | actuators | simulated [s] | end | real-time factor | CPU real-time factor | goal |")
    print("|---|---|---|---|---|---|---|")
    for label, r in results.items():
        goal = "reference" if r["goal_rtf"] is None else f">= {r['goal_rtf']:g}x"
        print(f"| {label} | {r['actuators']} | {r['sim_time_s']:.1f} | {r['end_reason']} | "
              f"{r['real_time_factor']:.2f}x | {r['cpu_real_time_factor']:.2f}x | {goal} |")
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=2) + "\n")
    return 0

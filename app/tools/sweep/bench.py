"""``python main.py bench sweep``: sessions per minute of a sweep on N local workers against one at a time.

Both legs run the same spec (``--runs`` scripted sessions of ``--world`` with ideal actuators, differing by
seed) through the sweep's own runner into fresh folders: one with ``--workers 1`` (one sequential session
process after another), one with ``--workers N`` (default 2). Reported: wall time, sessions per minute, and the
speed-up ratio (ideal: N on an otherwise idle machine with N free cores; sessions are single-threaded), with
the CPU time per session and the load average before each leg: other load on the machine shrinks the ratio.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import resource
import tempfile
import time
import tomllib
from pathlib import Path

from app.tools.sweep.runner import local_pool, run_sweep
from app.tools.sweep.spec import parse_spec


def leg(spec_text: str, workers: int, folder: Path) -> dict[str, float]:
    """One sweep of the spec on ``workers`` local workers: wall time [s], sessions per minute, failures."""
    spec = parse_spec(tomllib.loads(spec_text), folder / "bench.toml")
    load = os.getloadavg()[0]
    cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    with local_pool(workers) as pool:
        counts = run_sweep(spec, folder / f"out-{workers}", pool, io.StringIO())
    wall = time.perf_counter() - start
    cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (cpu1.ru_utime - cpu0.ru_utime) + (cpu1.ru_stime - cpu0.ru_stime)
    return {"workers": workers, "sessions": counts["ran"], "failed": counts["failed"], "wall_s": wall,
            "sessions_per_min": 60.0 * counts["ran"] / wall, "cpu_s_per_session": cpu / max(counts["ran"], 1),
            "load_before": load}


def main(argv: list[str]) -> int:
    """Run the benchmark; prints a Markdown table and optionally writes ``--json``."""
    p = argparse.ArgumentParser(prog="python main.py bench sweep", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--runs", type=int, default=8, help="sessions per leg (default 8)")
    p.add_argument("--workers", type=int, default=2, help="workers of the parallel leg (default 2)")
    p.add_argument("--world", default="pin_place", help="task world of every session (default pin_place)")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="session length [s] (default: until the world's task ends)")
    p.add_argument("--json", type=Path, default=None, metavar="FILE", help="also write the results as JSON")
    args = p.parse_args(argv)
    duration = f"duration = {args.duration}\n" if args.duration is not None else ""
    text = (f'[base]\nworld = "{args.world}"\ndriver = "scripted"\nactuators = "ideal"\n{duration}'
            f"[axes]\nseed = {list(range(args.runs))}\n")
    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as scratch:
        legs = [leg(text, 1, Path(scratch)), leg(text, args.workers, Path(scratch))]
    ratio = legs[1]["sessions_per_min"] / legs[0]["sessions_per_min"]
    print(f"{args.runs} sessions of {args.world} (scripted, ideal actuators) per leg\n")
    print("| workers | sessions | failed | wall [s] | sessions / min | CPU [s] / session | load average before |\n"
          "|---|---|---|---|---|---|---|")
    for r in legs:
        print(f"| {r['workers']} | {r['sessions']} | {r['failed']} | {r['wall_s']:.1f} | {r['sessions_per_min']:.1f} "
              f"| {r['cpu_s_per_session']:.2f} | {r['load_before']:.1f} |")
    print(f"\nspeed-up of {args.workers} workers over one sequential process: {ratio:.2f}x (ideal {args.workers}x "
          f"with {args.workers} idle cores; this machine has {os.cpu_count()} cores and a load average of "
          f"{os.getloadavg()[0]:.1f})")
    if args.json is not None:
        args.json.write_text(json.dumps({"legs": legs, "ratio": ratio}, indent=2) + "\n")
    return 1 if any(r["failed"] for r in legs) else 0

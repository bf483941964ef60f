"""``python main.py sweep SPEC.toml [--workers N] [--scheduler ADDRESS] [--out DIR]``: batch headless sessions.

Runs every session of the spec (the product of its axes, or its explicit list; see docs/sweeps.md) that has not
already succeeded under DIR, each as ``python main.py --headless ...`` in a fresh process: N at a time on this
machine (default: one per core), or on a Dask cluster with ``--scheduler tcp://HOST:8786``. Writes into DIR
(default ``sweeps/<spec name>/``): ``runs/KEY/`` per run (metrics.json, commands.jsonl, session.rrd with
``record = true``, argv.json, status.json, stdout/stderr tails), ``results.parquet`` and ``results.csv``, and
``report.md`` with one plot per axis. Exit status 0 when every run succeeded, 1 when some failed (the others
still ran), 130 when interrupted (re-run the same command to finish).
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
from pathlib import Path

from app.core.errors import ConfigError
from app.tools.sweep.grouped import write_report
from app.tools.sweep.results import collect, columns, write_table
from app.tools.sweep.runner import BACKENDS, SweepError, run_sweep
from app.tools.sweep.spec import SweepSpec, load_spec
from app.tools.sweep.task import ENV_DEFAULTS, ROOT


def session_flags() -> set[str]:
    """The flags ``python main.py`` accepts (from its ``--help``: the CLI's public interface), without "--"."""
    proc = subprocess.run([sys.executable, "main.py", "--help"], cwd=ROOT, capture_output=True, text=True,
                          env={**ENV_DEFAULTS, **os.environ}, stdin=subprocess.DEVNULL, timeout=120)
    if proc.returncode != 0:
        raise SweepError(f"`python main.py --help` failed ({proc.stderr.strip()[-300:]}); fix the session CLI first")
    return {flag[2:] for flag in re.findall(r"(?<![\w-])--[a-z][a-z0-9-]*", proc.stdout)}


def finish(spec: SweepSpec, out: Path, counts: dict[str, int]) -> list[Path]:
    """Write the results table and the grouped report of everything that has ended under ``out``."""
    rows = collect(spec, out)
    return [*write_table(rows, out, columns(spec)), write_report(spec, rows, out, counts)]


def main(argv: list[str]) -> int:
    """Entry point of ``python main.py sweep``."""
    p = argparse.ArgumentParser(prog="python main.py sweep", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("spec", type=Path, help="the sweep spec (TOML)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="sessions at a time on this machine (default: one per core)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on the Dask cluster of this scheduler (tcp://HOST:8786) instead of locally")
    p.add_argument("--out", type=Path, default=None, metavar="DIR", help="output folder (default sweeps/<spec name>)")
    args = p.parse_args(argv)
    if args.scheduler is not None and args.workers is not None:
        raise ConfigError("--workers sets the local pool; with --scheduler the cluster's worker threads set how many "
                          "runs go at once: give one of the two")
    spec = load_spec(args.spec)
    spec.check_flags(session_flags())
    out = args.out if args.out is not None else Path("sweeps") / args.spec.stem
    backend, option = ("dask", args.scheduler) if args.scheduler else ("pool", args.workers or os.cpu_count() or 1)
    counts = {"ran": 0, "failed": 0, "skipped": 0}
    try:
        with BACKENDS[backend](option) as submit:
            counts = run_sweep(spec, out, submit)
    except KeyboardInterrupt:
        finish(spec, out, counts)
        print(f"sweep interrupted; the runs that ended are in {out}; run the same command again to finish",
              file=sys.stderr)
        return 130
    files = finish(spec, out, counts)
    print(f"sweep: {counts['ran']} runs ({counts['failed']} failed), {counts['skipped']} skipped (done before); "
          f"{', '.join(str(f) for f in files)}")
    return 1 if counts["failed"] else 0

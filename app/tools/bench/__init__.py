"""Benchmarks by name: ``python main.py bench NAME [options]``. Each module defines ``main(argv) -> int``."""

from __future__ import annotations

import importlib

from app.core.errors import UnknownNameError

BENCH_MODULES: dict[str, str] = {
    "core": "app.tools.bench.core",
    "resolvers": "app.tools.bench.resolvers",
    "hydraulics": "app.tools.bench.hydraulics",
    "worlds": "app.tools.bench.worlds",
    "feedback": "app.tools.bench.feedback",
    "tracking": "app.tools.bench.hydraulic_goals",
}


def run_bench(name: str, argv: list[str]) -> int:
    """Run the benchmark ``name`` with its own options ``argv``."""
    if name not in BENCH_MODULES:
        raise UnknownNameError("benchmark", name, BENCH_MODULES)
    return int(importlib.import_module(BENCH_MODULES[name]).main(argv))

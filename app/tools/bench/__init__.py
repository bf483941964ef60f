"""Benchmarks by name: ``python main.py bench NAME [options]``. Each entry is a lazy ``main(argv) -> int``."""

from __future__ import annotations

from collections.abc import Callable

from app.core.registry import Registry

BENCHMARKS: Registry[Callable[[list[str]], int]] = Registry("benchmark", {
    "core": "app.tools.bench.core:main",
    "resolvers": "app.tools.bench.resolvers:main",
    "hydraulics": "app.tools.bench.hydraulics:main",
    "worlds": "app.tools.bench.worlds:main",
    "feedback": "app.tools.bench.feedback:main",
    "sweep": "app.tools.sweep.bench:main",
    "remote": "app.tools.bench.remote:main",
    "tracking": "app.tools.bench.hydraulic_goals:main",
    "soak": "app.tools.bench.soak:main",
    "cameras": "app.tools.bench.cameras:main",
})


def run_bench(name: str, argv: list[str]) -> int:
    """Run the benchmark ``name`` with its own options ``argv`` (UnknownNameError lists the valid names)."""
    return int(BENCHMARKS.get(name)(argv))

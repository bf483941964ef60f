"""Redundancy resolvers by ``--resolver`` name (see docs/resolvers.md).

``seed*`` are the dissertation's lock-n-joints method with different selection criteria
(app/control/resolvers/criteria.py); the rest are the field's baselines behind the same interface. Entries are
lazy: listing the names imports no resolver.
"""

from __future__ import annotations

from collections.abc import Callable

from app.control.resolvers.base import Resolver, ResolverInput, ResolverResult
from app.control.resolvers.criteria import CRITERIA, SelectionCriterion
from app.core.registry import Registry

RESOLVERS: Registry[Callable[[], Resolver]] = Registry("resolver")
RESOLVERS.register("seed", "app.control.resolvers.seed:SeedResolver")  # smallest max |qd| (the dissertation's)
RESOLVERS.register("seed-norm", "app.control.resolvers.seed:SeedResolver", "norm")
RESOLVERS.register("seed-limits", "app.control.resolvers.seed:SeedResolver", "limits")
RESOLVERS.register("seed-manip", "app.control.resolvers.seed:SeedResolver", "manipulability")
RESOLVERS.register("seed-mix", "app.control.resolvers.seed:SeedResolver", "weighted")
RESOLVERS.register("pinv", "app.control.resolvers.pinv:PinvResolver")
RESOLVERS.register("wpinv", "app.control.resolvers.pinv:WeightedPinvResolver")
RESOLVERS.register("dls", "app.control.resolvers.dls:DampedLeastSquaresResolver")
RESOLVERS.register("wln", "app.control.resolvers.wln:WeightedLeastNormResolver")
RESOLVERS.register("nullspace-limits", "app.control.resolvers.nullspace:NullSpaceResolver", "limits")
RESOLVERS.register("nullspace-manip", "app.control.resolvers.nullspace:NullSpaceResolver", "manipulability")


def make_resolver(name: str) -> Resolver:
    """A new resolver registered as ``name`` (UnknownNameError lists the valid names)."""
    resolver = RESOLVERS.get(name)()
    resolver.name = name
    return resolver


__all__ = ["CRITERIA", "RESOLVERS", "Resolver", "ResolverInput", "ResolverResult", "SelectionCriterion",
           "make_resolver"]

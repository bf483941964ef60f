"""Redundancy resolvers by ``--resolver`` name (see docs/resolvers.md).

``seed*`` are the dissertation's lock-n-joints method with different selection criteria
(app/control/resolvers/criteria.py); the rest are the field's baselines behind the same interface.
"""

from __future__ import annotations

from collections.abc import Callable

from app.control.resolvers.base import Resolver, ResolverInput, ResolverResult
from app.control.resolvers.criteria import CRITERIA, SelectionCriterion
from app.control.resolvers.dls import DampedLeastSquaresResolver
from app.control.resolvers.nullspace import NullSpaceResolver
from app.control.resolvers.pinv import PinvResolver, WeightedPinvResolver
from app.control.resolvers.seed import SeedResolver
from app.control.resolvers.wln import WeightedLeastNormResolver
from app.core.registry import Registry

RESOLVERS: Registry[Callable[[], Resolver]] = Registry("resolver")
RESOLVERS.register("seed", SeedResolver)  # smallest max |qd| (the dissertation's criterion)
RESOLVERS.register("seed-norm", lambda: SeedResolver("norm"))
RESOLVERS.register("seed-limits", lambda: SeedResolver("limits"))
RESOLVERS.register("seed-manip", lambda: SeedResolver("manipulability"))
RESOLVERS.register("seed-mix", lambda: SeedResolver("weighted"))
RESOLVERS.register("pinv", PinvResolver)
RESOLVERS.register("wpinv", WeightedPinvResolver)
RESOLVERS.register("dls", DampedLeastSquaresResolver)
RESOLVERS.register("wln", WeightedLeastNormResolver)
RESOLVERS.register("nullspace-limits", lambda: NullSpaceResolver("limits"))
RESOLVERS.register("nullspace-manip", lambda: NullSpaceResolver("manipulability"))


def make_resolver(name: str) -> Resolver:
    """A new resolver registered as ``name`` (UnknownNameError lists the valid names)."""
    resolver = RESOLVERS.get(name)()
    resolver.name = name
    return resolver


__all__ = ["CRITERIA", "RESOLVERS", "Resolver", "ResolverInput", "ResolverResult", "SelectionCriterion",
           "make_resolver"]

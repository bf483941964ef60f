"""Selection criteria of the seed resolver: which locked-joint candidate to command.

A criterion scores every well-conditioned candidate, shape (C, n) [rad/s], with a cost (C,); the
smallest cost wins. "After the step" means after applying the candidate for one control period
``dt_s``: ``q + qd dt_s``. Every candidate serves the same twist, so the one-step criteria ``limits`` and
``manipulability`` compare equal task progress; being myopic, they favour large joint motion (see the
benchmark in docs/benchmarks.md), which ``weighted`` tempers with the dissertation's ``max_abs``.

Add one by subclassing :class:`SelectionCriterion` and registering it in :data:`CRITERIA`
(see docs/resolvers.md).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping

import numpy as np

from app.control.resolvers.base import ResolverInput
from app.control.resolvers.kinematics import limit_distance, manipulability_gradient
from app.core.errors import ConfigError
from app.core.registry import Registry


class SelectionCriterion(ABC):
    """Cost of each candidate joint-velocity vector; the smallest wins."""

    name: str = ""

    @abstractmethod
    def cost(self, problem: ResolverInput, candidates: np.ndarray) -> np.ndarray:
        """Cost (C,) of each candidate (C, n) [rad/s] for ``problem``."""


class MaxAbsChange(SelectionCriterion):
    """The dissertation's criterion (section 4.4.1): the smallest largest joint change max_i |qd_i|."""

    name = "max_abs"

    def cost(self, problem: ResolverInput, candidates: np.ndarray) -> np.ndarray:
        return np.abs(candidates).max(axis=1)


class SmallestNorm(SelectionCriterion):
    """The smallest Euclidean norm ||qd||_2 (the minimum-norm solution restricted to the candidates)."""

    name = "norm"

    def cost(self, problem: ResolverInput, candidates: np.ndarray) -> np.ndarray:
        return np.sqrt(np.einsum("ci,ci->c", candidates, candidates))


class LimitDistance(SelectionCriterion):
    """The largest distance to the nearest joint limit after the step, as a fraction of each joint's half range."""

    name = "limits"

    def cost(self, problem: ResolverInput, candidates: np.ndarray) -> np.ndarray:
        after = problem.q + candidates * problem.dt_s  # (C, n)
        return -np.min(limit_distance(after, problem.lower, problem.upper), axis=1)


class Manipulability(SelectionCriterion):
    """The largest Yoshikawa manipulability after the step, to first order: w + dt (dw/dq . qd)."""

    name = "manipulability"

    def cost(self, problem: ResolverInput, candidates: np.ndarray) -> np.ndarray:
        w, grad = manipulability_gradient(problem.jacobian)
        return -(w + problem.dt_s * (candidates @ grad))


class Weighted(SelectionCriterion):
    """A weighted sum of other criteria, each rescaled over the candidates to [0, 1] (0 best, 1 worst).

    Args:
        weights: criterion name -> weight >= 0 (at least one > 0). The rescaling makes the weights
            unit-free: a weight is the share of the decision given to that criterion.
    """

    name = "weighted"
    DEFAULT_WEIGHTS: Mapping[str, float] = {"max_abs": 0.7, "limits": 0.2, "manipulability": 0.1}

    def __init__(self, weights: Mapping[str, float] | None = None) -> None:
        weights = dict(self.DEFAULT_WEIGHTS if weights is None else weights)
        if not weights or any(not w >= 0 for w in weights.values()) or not sum(weights.values()) > 0:
            raise ConfigError(f"weighted criterion needs weights >= 0 with a positive sum, got {weights}")
        if "weighted" in weights:
            raise ConfigError("the weighted criterion cannot contain itself; choose from "
                              + ", ".join(n for n in CRITERIA.names() if n != "weighted"))
        self.parts = [(make_criterion(name), float(w)) for name, w in weights.items() if w > 0]

    def cost(self, problem: ResolverInput, candidates: np.ndarray) -> np.ndarray:
        total = np.zeros(candidates.shape[0])
        for criterion, weight in self.parts:
            c = criterion.cost(problem, candidates)
            span = float(np.max(c) - np.min(c))
            if span > 0:
                total += weight * (c - np.min(c)) / span
        return total


CRITERIA: Registry[Callable[[], SelectionCriterion]] = Registry("selection criterion")
for _cls in (MaxAbsChange, SmallestNorm, LimitDistance, Manipulability, Weighted):
    CRITERIA.register(_cls.name, _cls)


def make_criterion(name: str) -> SelectionCriterion:
    """A new criterion registered as ``name`` (UnknownNameError lists the valid names)."""
    return CRITERIA.get(name)()

"""The Resolver contract: task-space twist -> joint velocities for a redundant arm.

Every resolver maps a desired tool twist ``dx`` (6,) [m/s, rad/s] in world axes, given the
world-frame geometric Jacobian ``J`` (6, n) at the measured joints, to joint velocities (n,)
[rad/s]. Resolvers keep the command's magnitude (they do not normalise joint changes); the
safety layer (app/control/safety.py) then enforces the arm's limits on every resolver's output alike.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class ResolverInput:
    """One resolution problem.

    Attributes:
        jacobian: world-frame geometric Jacobian of the tool origin, shape (6, n), rows [m/s] x3 then [rad/s] x3
            (pinocchio LOCAL_WORLD_ALIGNED); revolute columns [v; z], prismatic columns [z; 0].
        twist: desired tool twist, shape (6,), [m/s] x3 then [rad/s] x3, world axes.
        q: measured joint positions [rad] (prismatic [m]), shape (n,).
        lower, upper: joint limits [rad], shape (n,).
        velocity_limit: joint speed limits [rad/s], shape (n,).
        dt_s: control period [s] (how long the result will be applied).
    """

    jacobian: np.ndarray
    twist: np.ndarray
    q: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    velocity_limit: np.ndarray
    dt_s: float


@dataclass(frozen=True)
class ResolverResult:
    """Joint velocities [rad/s] (n,), the chosen candidate (-1 when the method has none) and extras.

    ``info`` holds method-specific numbers, e.g. the seed resolver's ``candidates`` (how many were
    well-conditioned), ``locked_0``..``locked_{n-1}`` (joints held still) and ``fallback`` (1 when it
    fell back to damped least squares).
    """

    qd: np.ndarray
    candidate: int = -1
    info: dict[str, float] = field(default_factory=dict)


class Resolver(ABC):
    """Base class of every redundancy resolver (registered by name in app/control/resolvers/__init__.py)."""

    name: str = ""
    exact: bool = True  # J qd == twist away from singularities

    @abstractmethod
    def solve(self, problem: ResolverInput) -> ResolverResult:
        """Joint velocities for ``problem``; never returns NaN for a finite, non-singular problem."""

    def reset(self) -> None:
        """Forget state carried between calls (call when the arm is teleported or the resolver is switched in)."""
        return None  # stateless resolvers have nothing to forget

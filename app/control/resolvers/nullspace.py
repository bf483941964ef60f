"""Pseudo-inverse with a null-space gradient (gradient projection).

qd = J^+ dx + (I - J^+ J) z with z = k grad H: the projected gradient climbs a secondary objective H without
changing the tool twist (Liegeois 1977). Objectives:

- ``limits`` (Liegeois, "Automatic supervisory control of the configuration and behavior of multibody
  mechanisms", IEEE Trans. SMC 7(12), 1977): H = -sum ((q_i - mid_i) / half_i)^2, dH/dq_i =
  -2 (q_i - mid_i) / half_i^2 [1/rad];
- ``manipulability`` (Yoshikawa, "Manipulability of robotic mechanisms", Int. J. Robotics Research 4(2),
  1985): H = ln w, w = sqrt(det(J J^T)), with the analytic Hessian of app/control/resolvers/kinematics.py [1/rad].

``gain`` k [rad^2/s] (default 0.1) sets the step; z is then scaled down uniformly (a positive factor, so
still an ascent direction) until no |z_i| exceeds ``max_share`` (default 0.2) of joint i's speed limit.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from app.control.resolvers.base import Resolver, ResolverInput, ResolverResult
from app.control.resolvers.kinematics import manipulability_gradient
from app.core.errors import ConfigError, UnknownNameError


def _limits_gradient(problem: ResolverInput) -> np.ndarray:
    half = 0.5 * (problem.upper - problem.lower)
    return -2.0 * (problem.q - 0.5 * (problem.upper + problem.lower)) / (half * half)  # (n,) [1/rad]


def _log_manipulability_gradient(problem: ResolverInput) -> np.ndarray:
    w, grad = manipulability_gradient(problem.jacobian)
    return grad / w if w > 0 else np.zeros_like(grad)  # (n,) [1/rad]


OBJECTIVES: dict[str, Callable[[ResolverInput], np.ndarray]] = {
    "limits": _limits_gradient,
    "manipulability": _log_manipulability_gradient,
}


class NullSpaceResolver(Resolver):
    """Gradient projection (module docstring).

    Args:
        objective: "limits" or "manipulability".
        gain: k [rad^2/s] >= 0, the step along grad H.
        max_share: largest share of any joint's speed limit the null-space motion z may use, in [0, 1].
    """

    name = "nullspace"

    def __init__(self, objective: str = "limits", gain: float = 0.1, max_share: float = 0.2) -> None:
        if objective not in OBJECTIVES:
            raise UnknownNameError("null-space objective", objective, OBJECTIVES)
        if not gain >= 0.0 or not 0.0 <= max_share <= 1.0:
            raise ConfigError(f"null-space gain must be >= 0 and max_share in [0, 1], got {gain!r}, {max_share!r}")
        self.objective, self.gain, self.max_share = objective, float(gain), float(max_share)

    def solve(self, problem: ResolverInput) -> ResolverResult:
        jac = problem.jacobian
        pinv = np.linalg.pinv(jac)  # (n, 6)
        z = self.gain * OBJECTIVES[self.objective](problem)  # (n,) [rad/s]
        share = float(np.max(np.abs(z) / problem.velocity_limit))
        if share > self.max_share:
            z *= self.max_share / share
        z_null = z - pinv @ (jac @ z)  # (I - J^+ J) z
        return ResolverResult(pinv @ problem.twist + z_null, -1, {"null_speed": float(np.linalg.norm(z_null))})

"""Weighted least-norm joint-limit avoidance (Chan & Dubey 1995).

qd = W^-1 J^T (J W^-1 J^T)^-1 dx with W = diag(w_i),

    w_i = 1 + |dH/dq_i|   if |dH/dq_i| grew since the previous call (the joint moves toward a limit),
    w_i = 1               otherwise (moving away from a limit is not penalised),

H(q) = sum_i (q_max,i - q_min,i)^2 / (4 (q_max,i - q_i)(q_i - q_min,i)) (app/control/resolvers/kinematics.py). A joint
at its limit gets w = inf and is held still. Source: T. F. Chan and R. V. Dubey, "A weighted least-norm
solution based scheme for avoiding joint limits for redundant joint manipulators", IEEE Trans. Robotics and
Automation 11(2):286-292, 1995, eqs. 11-17. On the first call (no previous |dH/dq|) a joint counts as moving
toward its limit when the unweighted pseudo-inverse solution moves it toward that limit.
"""

from __future__ import annotations

import numpy as np

from app.control.resolvers.base import Resolver, ResolverInput, ResolverResult
from app.control.resolvers.kinematics import limit_cost_gradient
from app.control.resolvers.pinv import weighted_pinv_solve


class WeightedLeastNormResolver(Resolver):
    """Chan & Dubey's WLN (module docstring); keeps |dH/dq| of the previous call (``reset`` forgets it)."""

    name = "wln"

    def __init__(self) -> None:
        self._previous: np.ndarray | None = None

    def reset(self) -> None:
        self._previous = None

    def solve(self, problem: ResolverInput) -> ResolverResult:
        q = np.clip(problem.q, problem.lower, problem.upper)
        with np.errstate(divide="ignore", invalid="ignore"):  # a joint exactly at a limit: infinite gradient
            grad = np.abs(limit_cost_gradient(q, problem.lower, problem.upper))  # (n,)
            grad = np.where(np.isnan(grad), np.inf, grad)
            if self._previous is None or self._previous.shape != grad.shape:
                unweighted = np.linalg.pinv(problem.jacobian) @ problem.twist
                toward = unweighted * (2 * q - problem.lower - problem.upper) > 0
            else:
                toward = grad >= self._previous
        self._previous = grad
        inv_weights = np.where(toward, 1.0 / (1.0 + grad), 1.0)  # W^-1 (n,); 1 / inf = 0
        qd = weighted_pinv_solve(problem.jacobian, problem.twist, inv_weights)
        return ResolverResult(qd, -1, {"weighted_joints": float(np.count_nonzero(inv_weights < 1.0))})

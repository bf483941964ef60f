"""Damped least squares with adaptive damping from the smallest singular value.

qd = sum_i sigma_i / (sigma_i^2 + lambda^2) v_i u_i^T dx   (J = U S V^T), i.e. J^T (J J^T + lambda^2 I)^-1 dx,
with the damping switched on only near a singularity ("numerical filtering"):

    lambda^2 = 0                                        if sigma_min >= epsilon
    lambda^2 = (1 - (sigma_min / epsilon)^2) lambda_max^2  otherwise.

Sources: Wampler, "Manipulator inverse kinematic solutions based on vector formulations and damped
least-squares methods", IEEE Trans. SMC 16(1), 1986 (DLS); Nakamura & Hanafusa, ASME J. Dyn. Sys.
108(3), 1986; Maciejewski & Klein, "Numerical filtering for the operation of robotic manipulators through
kinematically singular configurations", J. Robotic Systems 5(6), 1988 (the adaptive lambda above);
Chiaverini, IEEE Trans. Robotics and Automation 13(3), 1997.

Defaults: epsilon = 0.05, lambda_max = 0.05, in the Jacobian's mixed units (rows [m] and [rad] per [rad]):
on the project's 3 m arm sigma_min is 0.045 at the elbow limit and below 0.05 in ~3 % of random poses.
"""

from __future__ import annotations

import numpy as np

from app.control.resolvers.base import Resolver, ResolverInput, ResolverResult
from app.core.errors import ConfigError

DEFAULT_EPSILON = 0.05  # sigma_min below which damping starts [mixed Jacobian units]
DEFAULT_LAMBDA_MAX = 0.05  # damping at sigma_min = 0 [same units]


def damping(sigma_min: float, epsilon: float = DEFAULT_EPSILON, lambda_max: float = DEFAULT_LAMBDA_MAX) -> float:
    """lambda^2 of the numerical-filtering rule above for the smallest singular value ``sigma_min``."""
    if sigma_min >= epsilon:
        return 0.0
    return (1.0 - (sigma_min / epsilon) ** 2) * lambda_max**2


def damped_solve(jac: np.ndarray, twist: np.ndarray, epsilon: float = DEFAULT_EPSILON,
                 lambda_max: float = DEFAULT_LAMBDA_MAX) -> tuple[np.ndarray, float, float]:
    """DLS joint velocities (n,) for ``twist`` (6,) with ``jac`` (6, n); returns (qd, sigma_min, lambda^2).

    Singular values exactly 0 contribute nothing (the undamped limit is the pseudo-inverse).
    """
    u, s, vt = np.linalg.svd(jac, full_matrices=False)  # u (6, 6), s (6,), vt (6, n)
    lam2 = damping(float(s[-1]), epsilon, lambda_max)
    denom = s * s + lam2
    gain = np.divide(s, denom, out=np.zeros_like(s), where=denom > 0)
    return vt.T @ (gain * (u.T @ twist)), float(s[-1]), lam2


class DampedLeastSquaresResolver(Resolver):
    """Adaptive damped least squares (see module docstring); not exact near singularities.

    Args:
        epsilon: sigma_min below which damping is applied [mixed Jacobian units], > 0.
        lambda_max: damping at a singularity [same units], >= 0.
    """

    name = "dls"
    exact = False

    def __init__(self, epsilon: float = DEFAULT_EPSILON, lambda_max: float = DEFAULT_LAMBDA_MAX) -> None:
        if not epsilon > 0 or not lambda_max >= 0:
            raise ConfigError(f"dls needs epsilon > 0 and lambda_max >= 0, got {epsilon!r}, {lambda_max!r}")
        self.epsilon, self.lambda_max = float(epsilon), float(lambda_max)

    def solve(self, problem: ResolverInput) -> ResolverResult:
        qd, sigma_min, lam2 = damped_solve(problem.jacobian, problem.twist, self.epsilon, self.lambda_max)
        return ResolverResult(qd, -1, {"sigma_min": sigma_min, "damping": float(np.sqrt(lam2))})

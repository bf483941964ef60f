"""Pseudo-inverse resolvers: Moore-Penrose and the dissertation's weighted pseudo-inverse.

- ``pinv``: qd = J^+ dx, J^+ = J^T (J J^T)^-1, the minimum-norm solution. Source: Whitney, "Resolved motion
  rate control of manipulators and human prostheses", IEEE Trans. Man-Machine Systems 10(2), 1969; the
  dissertation's section 4.3.1.1.
- ``wpinv``: qd = W^-1 J^T (J W^-1 J^T)^-1 dx, which minimises qd^T W qd. Source: the dissertation's
  section 4.3.1.1 after Beiner & Mattila, 1999, p. 176; Whitney 1969. The default W = diag(1 / qd_max^2)
  minimises the sum of squared joint speeds as fractions of each joint's speed limit, so a slow joint
  (the rail, a heavy shoulder) moves less.
"""

from __future__ import annotations

import numpy as np

from app.control.resolvers.base import Resolver, ResolverInput, ResolverResult
from app.core.errors import ConfigError


def weighted_pinv_solve(jac: np.ndarray, twist: np.ndarray, inv_weights: np.ndarray) -> np.ndarray:
    """W^-1 J^T (J W^-1 J^T)^-1 dx for W = diag(1 / inv_weights) (inv_weights (n,) >= 0; 0 locks a joint).

    Evaluated as W^-1/2 pinv(J W^-1/2) dx (the same matrix when J W^-1/2 has full row rank, and the
    least-squares answer when it does not), so a locked joint never makes it blow up.
    """
    root = np.sqrt(inv_weights)  # (n,)
    return root * (np.linalg.pinv(jac * root) @ twist)


class PinvResolver(Resolver):
    """qd = pinv(J) @ dx with numpy's SVD-based pseudo-inverse."""

    name = "pinv"

    def solve(self, problem: ResolverInput) -> ResolverResult:
        return ResolverResult(np.linalg.pinv(problem.jacobian) @ problem.twist)


class WeightedPinvResolver(Resolver):
    """Weighted pseudo-inverse (module docstring).

    Args:
        weights: the diagonal of W, shape (n,), > 0; None: 1 / velocity_limit^2 of the problem's arm.
    """

    name = "wpinv"

    def __init__(self, weights: np.ndarray | None = None) -> None:
        if weights is not None:
            weights = np.asarray(weights, dtype=float)
            if weights.ndim != 1 or not np.all(weights > 0) or not np.all(np.isfinite(weights)):
                raise ConfigError(f"wpinv weights must be a 1-D vector of finite values > 0, got {weights}")
        self.weights = weights

    def solve(self, problem: ResolverInput) -> ResolverResult:
        if self.weights is None:
            inv_weights = problem.velocity_limit**2
        elif self.weights.shape != (problem.jacobian.shape[1],):
            raise ConfigError(f"wpinv has {self.weights.size} weights; this arm has {problem.jacobian.shape[1]} joints")
        else:
            inv_weights = 1.0 / self.weights
        return ResolverResult(weighted_pinv_solve(problem.jacobian, problem.twist, inv_weights))

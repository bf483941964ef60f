"""Safety layer every resolver's output passes through before it reaches the actuators.

Limiters, in order; ``limiter`` reports the one that cut the command most (ties: the earlier one),
``limiters`` every one that acted:

- ``nonfinite``: a NaN or inf joint velocity -> the whole tick commands zero and ``event`` says why;
- ``position``: a joint that would pass its limit minus ``margin_rad`` within one control period is
  stopped at that boundary, and (twist mode) the rest of the arm re-solves what remains of the
  resolver's twist by damped least squares, so the command is still served where the other joints can;
- ``singularity`` (twist mode): with sigma_min the smallest singular value of J, below ``sigma_slow`` a
  command that would lower sigma_min (predicted one period ahead with the kinematic Hessian) is slowed
  by (sigma_min - sigma_stop) / (sigma_slow - sigma_stop) and never taken below ``sigma_stop``; a command
  that raises sigma_min passes at full speed, so the operator can always back out (MoveIt Servo's
  behaviour, with its "stuck at the singularity" failure avoided);
- ``velocity``: if any |qd_i| exceeds its limit the whole vector is scaled by one factor, which keeps
  the tool's direction (never clipped per joint).

The singularity and velocity limiters scale the whole vector, so the achieved twist stays parallel to
the resolver's. sigma_min and the thresholds are in the Jacobian's mixed units ([m] rows for linear,
[rad] rows for angular velocity, per [rad] of joint motion); defaults suit arms of about a metre's reach.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from app.control.resolvers.base import Resolver, ResolverInput
from app.control.resolvers.dls import damped_solve
from app.control.resolvers.kinematics import jacobian_rate
from app.core.errors import ConfigError

log = logging.getLogger(__name__)
LIMITERS = ("nonfinite", "position", "singularity", "velocity")


@dataclass(frozen=True)
class SafetyResult:
    """What the actuators get and what acted.

    Attributes:
        qd: filtered joint velocities [rad/s], shape (n,).
        limiter: the limiter that cut the command most ("" none); limiters: all that acted, in order.
        severity: how hard ``limiter`` acted, in [0, 1] (0 none, 1 motion stopped).
        sigma_min: smallest singular value of J (NaN when no Jacobian was given); manipulability:
            sqrt(det(J J^T)) (NaN likewise).
        event: a message for the session log ("" none), e.g. why a tick commanded zero.
        info: the resolver's extras (twist mode), e.g. the seed resolver's ``locked_k`` joints.
    """

    qd: np.ndarray
    limiter: str = ""
    severity: float = 0.0
    sigma_min: float = float("nan")
    manipulability: float = float("nan")
    limiters: tuple[str, ...] = ()
    event: str = ""
    info: dict[str, float] = field(default_factory=dict)


@dataclass
class SafetyLayer:
    """Joint position, singularity and joint velocity limits (module docstring).

    Args:
        lower, upper: joint limits [rad], shape (n,).
        velocity_limit: joint speed limits [rad/s], shape (n,), > 0.
        margin_rad: distance [rad] from each limit that is never entered, >= 0 and < half of every range.
        sigma_slow: sigma_min below which approaching commands slow down, > sigma_stop.
        sigma_stop: sigma_min below which approaching commands stop, >= 0.
    """

    lower: np.ndarray
    upper: np.ndarray
    velocity_limit: np.ndarray
    margin_rad: float = 0.01
    sigma_slow: float = 0.05
    sigma_stop: float = 0.01

    def __post_init__(self) -> None:
        self.lower, self.upper, self.velocity_limit = (
            np.asarray(v, dtype=float) for v in (self.lower, self.upper, self.velocity_limit))
        n = self.lower.shape
        if len(n) != 1 or self.upper.shape != n or self.velocity_limit.shape != n:
            raise ConfigError(f"safety limits need equal 1-D shapes, got lower {self.lower.shape}, upper "
                              f"{self.upper.shape}, velocity_limit {self.velocity_limit.shape}")
        if not np.all(self.upper > self.lower) or not np.all(self.velocity_limit > 0):
            raise ConfigError("safety limits need lower < upper and velocity_limit > 0 for every joint")
        half = 0.5 * float(np.min(self.upper - self.lower))
        if not 0.0 <= self.margin_rad < half:
            raise ConfigError(f"--limit-margin {self.margin_rad:g} rad must lie in [0, {half:.4g}) rad: below half the "
                              "smallest joint range of this arm; pass a smaller --limit-margin")
        if not 0.0 <= self.sigma_stop < self.sigma_slow:
            raise ConfigError(f"--sigma-stop ({self.sigma_stop:g}) must lie in [0, --sigma-slow ({self.sigma_slow:g}))")
        self._inner_low = self.lower + self.margin_rad  # [rad] the margins' edges (bounds() every tick)
        self._inner_high = self.upper - self.margin_rad

    def resolve(self, resolver: Resolver, problem: ResolverInput) -> tuple[SafetyResult, int]:
        """Run ``resolver`` on ``problem`` under every limiter; returns the result and the chosen candidate."""
        result = resolver.solve(problem)
        jac, q, dt = problem.jacobian, problem.q, problem.dt_s
        singular_values = np.linalg.svd(jac, compute_uv=False)
        sigma, manip = float(singular_values[-1]), float(singular_values.prod())
        qd = np.asarray(result.qd, dtype=float)
        if qd.shape != q.shape or not np.isfinite(qd).all():
            return self._nonfinite(q, f"resolver {resolver.name!r} returned {qd!r}", sigma, manip), -1
        acted: list[tuple[str, float]] = []
        low, high = self.bounds(q, dt)
        over = (qd > high) | (qd < low)
        if over.any():
            qd, unserved = self._reresolve(qd, over, low, high, jac)
            acted.append(("position", unserved))
        if sigma < self.sigma_slow:  # predict with the step the velocity limit will allow
            ratio = max(1.0, float(np.max(np.abs(qd) / self.velocity_limit)))
            scale = self._singularity_scale(qd / ratio, jac, sigma, dt)
            if scale < 1.0:
                qd = qd * scale
                acted.append(("singularity", 1.0 - scale))
        qd = self._velocity(qd, acted)
        if acted and not np.isfinite(qd).all():  # (untouched, qd is the resolver's finite output)
            return self._nonfinite(q, "a limiter produced a non-finite joint velocity", sigma, manip), -1
        return _result(qd, acted, sigma, manip, result.info), result.candidate

    def filter(self, qd: np.ndarray, q: np.ndarray, dt_s: float, jacobian: np.ndarray | None = None) -> SafetyResult:
        """Position and velocity limits on a joint-space command ``qd`` [rad/s] at ``q`` [rad] for one period
        ``dt_s`` [s] (joint jog / joint position modes). ``jacobian`` (6, n), if given, only feeds sigma_min and
        manipulability for telemetry."""
        sigma = manip = float("nan")
        if jacobian is not None:
            singular_values = np.linalg.svd(jacobian, compute_uv=False)
            sigma, manip = float(singular_values[-1]), float(singular_values.prod())
        qd = np.asarray(qd, dtype=float)
        if qd.shape != q.shape or not np.isfinite(qd).all():
            return self._nonfinite(q, f"joint command {qd!r} is not finite", sigma, manip)
        acted: list[tuple[str, float]] = []
        low, high = self.bounds(q, dt_s)
        clipped = np.minimum(np.maximum(qd, low), high)  # np.clip's values, without its wrapper
        if (clipped != qd).any():
            removed = float((np.abs(qd - clipped) / self.velocity_limit).max())
            acted.append(("position", min(1.0, removed)))
            qd = clipped
        return _result(self._velocity(qd, acted), acted, sigma, manip)

    # -- limiters ------------------------------------------------------------------------------------------
    def bounds(self, q: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Joint velocity interval [low, high] (n,) [rad/s] that keeps q + qd dt inside the margins (contains 0)."""
        low = np.minimum((self._inner_low - q) / dt, 0.0)
        high = np.maximum((self._inner_high - q) / dt, 0.0)
        return low, high

    def _reresolve(self, qd: np.ndarray, over: np.ndarray, low: np.ndarray, high: np.ndarray,
                   jac: np.ndarray) -> tuple[np.ndarray, float]:
        """Stop the joints in ``over`` at their boundary and re-solve the twist ``J qd`` with the others;
        returns the new qd and the share of that twist left unserved, in [0, 1]."""
        target = jac @ qd  # (6,) the twist the resolver meant
        locked = np.zeros(qd.shape, dtype=bool)
        out = qd.copy()
        for _ in range(qd.size):
            locked |= over
            out[locked] = np.clip(out[locked], low[locked], high[locked])
            free = ~locked
            if not np.any(free):
                break
            out[free], _, _ = damped_solve(jac[:, free], target - jac[:, locked] @ out[locked])
            over = free & ((out > high) | (out < low))
            if not np.any(over):
                break
        out = np.clip(out, low, high)
        size = float(np.linalg.norm(target))
        return out, (min(1.0, float(np.linalg.norm(target - jac @ out)) / size) if size > 0 else 0.0)

    def _singularity_scale(self, qd: np.ndarray, jac: np.ndarray, sigma: float, dt: float) -> float:
        """Speed scale in [0, 1] for a command ``qd`` (within the speed limits) near a singularity; 1 when it
        does not lower sigma_min."""
        ahead = float(np.linalg.svd(jac + dt * jacobian_rate(jac, qd), compute_uv=False)[-1])
        if not ahead < sigma:
            return 1.0
        scale = min(1.0, max(0.0, (sigma - self.sigma_stop) / (self.sigma_slow - self.sigma_stop)))
        if sigma + scale * (ahead - sigma) < self.sigma_stop:  # first order in the scale: stop at sigma_stop
            scale = max(0.0, sigma - self.sigma_stop) / (sigma - ahead)
        return scale

    def _velocity(self, qd: np.ndarray, acted: list[tuple[str, float]]) -> np.ndarray:
        ratio = float((np.abs(qd) / self.velocity_limit).max())
        if ratio <= 1.0:
            return qd
        acted.append(("velocity", 1.0 - 1.0 / ratio))
        return qd / ratio

    def _nonfinite(self, q: np.ndarray, why: str, sigma: float, manip: float) -> SafetyResult:
        event = f"{why}; commanding zero joint velocity this tick"
        log.warning(event)
        return SafetyResult(np.zeros_like(q, dtype=float), "nonfinite", 1.0, sigma, manip, ("nonfinite",), event)


def _result(qd: np.ndarray, acted: list[tuple[str, float]], sigma: float, manip: float,
            info: dict[str, float] | None = None) -> SafetyResult:
    info = {} if info is None else info
    if not acted:
        return SafetyResult(qd, "", 0.0, sigma, manip, (), "", info)
    name, severity = max(acted, key=lambda item: item[1])  # first of equals wins (max keeps the first)
    return SafetyResult(qd, name, float(severity), sigma, manip, tuple(a for a, _ in acted), "", info)

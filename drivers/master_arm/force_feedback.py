"""The master arm's force-feedback law: virtual walls at the slave's joint limits plus the slave's contact wrench.

Per slave joint i, in the slave's joint coordinates (torques [N m] felt at the master joint):

* wall: with ``d_i`` the distance [rad] of the master's (mapped, unclipped) angle to the nearer slave limit and
  ``p_i = max(0, wall_width - d_i)`` (``d_i`` is negative past the limit, so the wall keeps rising there),
  ``tau_wall = -side_i (k p_i + c max(0, side_i qd_i))`` with ``side_i`` +1 toward the upper limit, -1 toward
  the lower: a spring over the last ``wall_width_deg`` and a damper that only resists motion into the wall;
* contact: ``tau_contact = contact_scale * J^T w``: ``w`` the wrench (force [N], moment [N m]) the environment
  exerts on the slave's tool, world-aligned, about the tool origin; ``J`` the slave's (6, n) world-aligned
  Jacobian at the tool origin (linear rows first), so the operator feels what the slave's joints feel;
* ``tau = clip(tau_wall + tau_contact, -max_torque, max_torque)``, and zero everywhere when the dead-man is
  released (or the link is not trusted). Non-finite inputs contribute nothing.

The angle is the master's own, not the slave's measured one: it has no transport or servo lag (the wall does not
lag the hand into an oscillation) and it keeps growing past the limit, where the slave's target is clipped.
Gains are master-side torques per slave-joint quantity; a master joint with ``sign = -1`` gets ``-tau``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from app.core.errors import ConfigError


@dataclass(frozen=True)
class ForceFeedbackLaw:
    """Gains and limits of the law (see the module docstring).

    Attributes:
        wall_width_deg: the wall begins this far [deg] inside each limit (> 0).
        wall_stiffness_nm_per_rad: spring rate [N m/rad] of the wall (>= 0).
        wall_damping_nms_per_rad: damping [N m s/rad] against motion into the wall (>= 0).
        contact_scale: master torque per slave joint torque from contact [N m/N m] (>= 0; 0: walls only).
        max_torque_nm: saturation [N m] per joint (> 0); the downlink sends torques as a fraction of it.
        enabled: False: no force at all (the master arm's LEDs still work).
    """

    wall_width_deg: float = 10.0
    wall_stiffness_nm_per_rad: float = 3.0
    wall_damping_nms_per_rad: float = 0.05
    contact_scale: float = 0.001
    max_torque_nm: float = 0.5
    enabled: bool = True

    def __post_init__(self) -> None:
        checks = {"wall_width_deg": self.wall_width_deg > 0, "max_torque_nm": self.max_torque_nm > 0,
                  "wall_stiffness_nm_per_rad": self.wall_stiffness_nm_per_rad >= 0,
                  "wall_damping_nms_per_rad": self.wall_damping_nms_per_rad >= 0,
                  "contact_scale": self.contact_scale >= 0}
        for name, ok in checks.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or not ok:
                limit = "> 0" if name in ("wall_width_deg", "max_torque_nm") else ">= 0"
                raise ConfigError(f"force feedback {name} must be a finite number {limit}, got {value!r}")

    def wall(self, q_rad: np.ndarray, qd_radps: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
        """Wall torques [N m], shape (n,), for master angles ``q_rad`` and speeds ``qd_radps`` mapped to the slave."""
        width, k, c = math.radians(self.wall_width_deg), self.wall_stiffness_nm_per_rad, self.wall_damping_nms_per_rad
        out = []
        for q, qd, lo, hi in zip(np.asarray(q_rad, dtype=float).tolist(), np.asarray(qd_radps, dtype=float).tolist(),
                                 np.asarray(lower, dtype=float).tolist(), np.asarray(upper, dtype=float).tolist(),
                                 strict=True):  # n is 7: plain floats beat a dozen numpy calls
            side = 1.0 if hi - q < q - lo else -1.0  # the nearer limit: +1 upper, -1 lower
            depth = width - min(hi - q, q - lo)  # [rad] into the wall (NaN for a non-finite angle)
            if not depth > 0:
                out.append(0.0)
                continue
            into = max(0.0, side * qd) if math.isfinite(qd) else 0.0  # speed into the wall [rad/s]
            tau = -side * (k * depth + c * into)
            out.append(tau if math.isfinite(tau) else 0.0)
        return np.array(out)

    def contact(self, jacobian: np.ndarray | None, wrench: np.ndarray | None, n: int) -> np.ndarray:
        """Contact torques [N m], shape (n,): ``contact_scale * J^T w`` (zeros without a finite J (6, n) and w (6,))."""
        if jacobian is None or wrench is None or self.contact_scale == 0:
            return np.zeros(n)
        j, w = np.asarray(jacobian, dtype=float), np.asarray(wrench, dtype=float)
        if j.shape != (6, n) or w.shape != (6,) or not (np.isfinite(j).all() and np.isfinite(w).all()):
            return np.zeros(n)
        return self.contact_scale * (j.T @ w)

    def torques(self, enabled: bool, q_rad: np.ndarray, qd_radps: np.ndarray, lower: np.ndarray,
                upper: np.ndarray, jacobian: np.ndarray | None = None,
                wrench: np.ndarray | None = None) -> np.ndarray:
        """Saturated master torques [N m], shape (n,), in the slave's joint coordinates (zero when not enabled)."""
        n = len(lower)
        if not (enabled and self.enabled):
            return np.zeros(n)
        tau = self.wall(q_rad, qd_radps, lower, upper) + self.contact(jacobian, wrench, n)
        return np.clip(tau, -self.max_torque_nm, self.max_torque_nm)

    def fractions(self, tau_nm: np.ndarray) -> np.ndarray:
        """``tau_nm`` as fractions of the maximum torque, in [-1, 1]."""
        top = self.max_torque_nm
        return np.array([max(-1.0, min(1.0, t / top)) if math.isfinite(t) else 0.0
                         for t in np.asarray(tau_nm, dtype=float).tolist()])

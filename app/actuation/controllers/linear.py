"""Linear joint controllers: rate (open or closed loop), PID with anti-windup, state feedback (B.4.1-B.4.2)."""

from __future__ import annotations

import numpy as np

from app.actuation.controllers.base import ControlInput, JointController
from app.core.errors import ConfigError


def _gain(owner: str, name: str, value: float | np.ndarray) -> np.ndarray:
    """A gain >= 0, scalar or one per joint (n,) (arrays let test rigs run several settings at once)."""
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ConfigError(f"{owner}: {name} must be a finite gain >= 0, got {value!r}")
    return arr


class RateController(JointController):
    """The seed's rate_controller: joint speed reference -> valve spool through the flow equation.

    With ``tracking_gain_per_s`` = 0 it is open loop (the seed's); > 0 closes the loop on the integral
    of the speed reference: demand = qd_ref + gain * dz(q_ref - q), so load-dependent flow errors and
    leakage do not accumulate (the closed-loop velocity option for task-space driving). dz is a soft
    deadband of ``deadband_rad``, so encoder flicker does not reach the valves.
    """

    name = "rate"
    position_reference = False  # always follows the speed command (the loop's servo speed in position mode)

    def __init__(self, n: int, tracking_gain_per_s: float | np.ndarray = 0.0, deadband_rad: float = 0.0) -> None:
        super().__init__(n, deadband_rad)
        self.gain = _gain(self.name, "tracking_gain_per_s", tracking_gain_per_s)
        self.closed_loop = self.uses_reference = bool(np.any(self.gain > 0))

    def drive(self, inp: ControlInput) -> np.ndarray:
        if not self.closed_loop:
            return inp.to_spool(inp.qd_ref)
        e = inp.q_ref - inp.q
        e = np.sign(e) * np.maximum(np.abs(e) - self.deadband_rad, 0.0)
        return inp.to_spool(inp.qd_ref + self.gain * e)


class PidController(JointController):
    """u = qd_ref + kp e + ki int(e) + kd de/dt, e = q_ref - q, as a joint speed demand [rad/s].

    Anti-windup by conditional integration: the integral does not grow while the valve is saturated in
    the direction the error asks for; ``integral_limit_radps`` bounds ki * int(e) [rad/s].
    """

    name = "pid"

    def __init__(self, n: int, kp_per_s: float | np.ndarray = 1.0, ki_per_s2: float | np.ndarray = 0.0,
                 kd: float | np.ndarray = 0.0, integral_limit_radps: float = 0.5, feedforward: bool = True,
                 deadband_rad: float = 0.0) -> None:
        super().__init__(n, deadband_rad)
        self.kp = _gain(self.name, "kp_per_s", kp_per_s)
        self.ki = _gain(self.name, "ki_per_s2", ki_per_s2)
        self.kd = _gain(self.name, "kd", kd)
        self.limit = _gain(self.name, "integral_limit_radps", integral_limit_radps)
        self.feedforward = bool(feedforward)
        self.integral = np.zeros(n)  # int(e) dt [rad s]

    def reset(self) -> None:
        super().reset()
        self.integral = np.zeros(self.n)

    def drive(self, inp: ControlInput) -> np.ndarray:
        e = inp.q_ref - inp.q
        demand = self.kp * e + self.ki * self.integral + self.kd * (inp.qd_ref - inp.qd)
        if self.feedforward:
            demand = demand + inp.qd_ref
        spool = inp.to_spool(demand)
        if np.any(self.ki > 0):
            winding = (np.abs(spool) >= 1.0) & (np.sign(spool) == np.sign(e) * inp.spool_sign)
            held = np.abs(e) < self.deadband_rad
            self.integral = np.where(winding | held, self.integral, self.integral + e * inp.dt_s)
            bound = np.where(self.ki > 0, self.limit / np.maximum(self.ki, 1e-300), np.inf)
            self.integral = np.clip(self.integral, -bound, bound)
        return spool


class StateFeedbackController(JointController):
    """delta = N r - K x (B.4.2) with x = (q, qd): demand = qd_ref + k1 (s q_ref - q) - k2 qd [rad/s].

    ``reference_scale`` s scales the reference (N = s k1); s = 1 gives zero steady-state error on the
    hydraulic joint, which integrates the spool.
    """

    name = "state_feedback"

    def __init__(self, n: int, k_position_per_s: float | np.ndarray = 1.0, k_velocity: float | np.ndarray = 0.0,
                 reference_scale: float = 1.0, deadband_rad: float = 0.0) -> None:
        super().__init__(n, deadband_rad)
        self.k1 = _gain(self.name, "k_position_per_s", k_position_per_s)
        self.k2 = _gain(self.name, "k_velocity", k_velocity)
        self.scale = _gain(self.name, "reference_scale", reference_scale)

    def drive(self, inp: ControlInput) -> np.ndarray:
        return inp.to_spool(inp.qd_ref + self.k1 * (self.scale * inp.q_ref - inp.q) - self.k2 * inp.qd)

"""Output smoothing (``--aids smooth``): jerk-limited joint velocity references for coarse interfaces.

The safety layer's joint velocities become the target of Ruckig's velocity interface (the ``ruckig`` library,
time-optimal, per joint ``max_accel`` [rad/s^2] and ``max_jerk`` [rad/s^3]); each tick passes on the velocity
its trajectory reaches one tick later. A step of a coarse interface (a keyboard key, a phone tilt crossing its
dead band) becomes an S-curve. Two rules keep it safe:

- releasing the dead-man stops at once (the smoother's state is reset to rest): smoothing never delays a stop;
- the smoothed velocity is clipped to the safety layer's position bounds again, so lagging behind a deceleration
  never carries a joint past its limit margin.
"""

from __future__ import annotations

import numpy as np
from ruckig import ControlInterface, InputParameter, OutputParameter, Result, Ruckig

from app.core.errors import ConfigError


class JerkLimiter:
    """Per-joint jerk-limited velocity smoothing (module docstring).

    Args:
        velocity_limit: joint speed limits [rad/s] (n,); dt_s: the control tick [s].
        max_accel: acceleration limit [rad/s^2], > 0; max_jerk: jerk limit [rad/s^3], > 0 (scalars or (n,)).
    """

    def __init__(self, velocity_limit: np.ndarray, dt_s: float, max_accel: float | np.ndarray = 1.0,
                 max_jerk: float | np.ndarray = 8.0) -> None:
        n = len(velocity_limit)
        accel, jerk = (np.broadcast_to(np.asarray(v, dtype=float), (n,)) for v in (max_accel, max_jerk))
        if not (dt_s > 0 and np.all(accel > 0) and np.all(jerk > 0) and np.all(np.isfinite(accel))
                and np.all(np.isfinite(jerk))):
            raise ConfigError(f"smoothing: need dt_s > 0 [s] and finite max_accel, max_jerk > 0, got {dt_s}, "
                              f"{max_accel}, {max_jerk}")
        self.n, self.dt_s = n, dt_s
        self._otg = Ruckig(n, dt_s)
        self._in, self._out = InputParameter(n), OutputParameter(n)
        self._in.control_interface = ControlInterface.Velocity
        self._in.max_velocity = np.asarray(velocity_limit, dtype=float).tolist()
        self._in.max_acceleration, self._in.max_jerk = accel.tolist(), jerk.tolist()
        self._in.target_acceleration = [0.0] * n
        self.reset()

    def reset(self) -> None:
        """Come to rest at once (the next output starts from zero velocity and acceleration)."""
        self._in.current_position = [0.0] * self.n
        self._in.current_velocity = [0.0] * self.n
        self._in.current_acceleration = [0.0] * self.n
        self.qd = np.zeros(self.n)

    def apply(self, qd: np.ndarray, low: np.ndarray, high: np.ndarray, enable: bool = True) -> np.ndarray:
        """The smoothed velocity (n,) [rad/s] toward target ``qd`` (n,), within the position bounds ``low`` and
        ``high`` (n,) [rad/s] (:meth:`~app.control.safety.SafetyLayer.bounds`); zero and reset when not
        ``enable``. A target Ruckig rejects (non-finite) also stops and resets."""
        target = np.asarray(qd, dtype=float)
        if not enable or target.shape != (self.n,) or not np.all(np.isfinite(target)):
            self.reset()
            return np.zeros(self.n)
        self._in.target_velocity = target.tolist()
        if self._otg.update(self._in, self._out) not in (Result.Working, Result.Finished):
            self.reset()
            return np.zeros(self.n)
        out = np.clip(np.asarray(self._out.new_velocity), low, high)
        self._out.pass_to_input(self._in)
        if np.any(out != np.asarray(self._out.new_velocity)):  # a bound cut the trajectory: continue from there
            self._in.current_velocity = out.tolist()
            self._in.current_acceleration = [0.0] * self.n
        self.qd = out
        return out

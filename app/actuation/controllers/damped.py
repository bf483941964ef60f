"""The default controller for task-space driving: feedforward, observer feedback, active pressure damping.

Per joint, as a speed demand through the valve's flow inversion plus a pressure term on the spool:

    spool = to_spool(qd_ref + k_p (q_ref - q_hat)) - K_ce / k_v * HP(P_hat - P_model)

- ``qd_ref``, the resolver's joint speed, is the velocity feedforward; ``q_ref`` its integral.
- ``q_hat`` and ``P_hat`` come from the observer (app/actuation/hydraulics/observer.py), never from raw counts.
- The last term is active damping (dynamic pressure feedback, Mattila et al. 2017, section III): feeding the
  load pressure back into the flow acts like a larger flow-pressure coefficient K_ce, which damps the joint's
  oil-column mode; K_ce is scheduled per joint for a damping ratio ``damping_ratio`` from the present inertia:
  K_ce = C_h (2 zeta omega_h - b / J). Only the high-passed residual against the model's expected load pressure
  is fed back, so the term vanishes at steady state and does not make the joint soft against a steady load.
  A valve cannot damp a mode far beyond its own bandwidth (there the feedback arrives phase-lagged and only
  adds noise), so the gain fades out between omega_h tau_v = 1 and 2 (tau_v the valve lag): the light wrist
  joints, whose oil columns ring at 26-38 Hz, rely on their friction.
"""

from __future__ import annotations

import math

import numpy as np

from app.actuation.controllers.base import ControlInput, JointController
from app.actuation.controllers.linear import _gain
from app.core.errors import ConfigError


class DampedController(JointController):
    """Velocity feedforward + position feedback on the observer's angle + active damping (module docstring).

    Args:
        kp_per_s: position gain k_p [1/s] on q_ref - q_hat.
        damping_ratio: the oil-column damping ratio the pressure feedback aims for [-] (0: none).
        highpass_hz: corner of the pressure residual's high-pass filter [Hz].
        lead_s: acceleration feedforward d(qd_ref)/dt times this [s] (0: none).
        tolerance_rad: position errors under this are left to the feedforward [rad].
        pressure_deadband_pa: high-passed residuals under this are the estimate's noise, not a ringing [Pa].
        deadband_rad: hold band at rest (see JointController).
    """

    name = "damped"
    uses_observer = True

    def __init__(self, n: int, kp_per_s: float | np.ndarray = 0.5, damping_ratio: float | np.ndarray = 0.6,
                 highpass_hz: float = 2.0, lead_s: float = 0.0, tolerance_rad: float = 0.0,
                 pressure_deadband_pa: float = 1.0e5, deadband_rad: float = 0.0) -> None:
        super().__init__(n, deadband_rad)
        self.kp = _gain(self.name, "kp_per_s", kp_per_s)
        self.zeta = _gain(self.name, "damping_ratio", damping_ratio)
        if not (isinstance(highpass_hz, (int, float)) and 0 < highpass_hz < math.inf):
            raise ConfigError(f"{self.name}: highpass_hz must be a finite number > 0 [Hz], got {highpass_hz!r}")
        self.highpass_radps = 2.0 * math.pi * float(highpass_hz)
        self.slow: np.ndarray | None = None  # low-passed pressure residual [Pa] (n,)
        self.lead_s = float(lead_s)
        self.tolerance = _gain(self.name, "tolerance_rad", tolerance_rad)
        self.pressure_band = _gain(self.name, "pressure_deadband_pa", pressure_deadband_pa)
        self.accel = np.zeros(n)  # filtered d(qd_ref)/dt [rad/s^2]
        self.last_ref: np.ndarray | None = None
        self.damping_spool = np.zeros(n)  # this sample's active-damping term [-] (n,)
        self._alpha_dt, self._alpha = -1.0, 0.0  # the high-pass factor and the sampling period [s] it is for

    def reset(self) -> None:
        super().reset()
        self.slow = None
        self.accel = np.zeros(self.n)
        self.last_ref = None

    def drive(self, inp: ControlInput) -> np.ndarray:
        est, plant = inp.estimate, inp.plant
        if est is None or plant is None:
            raise ConfigError("the damped controller needs the hydraulic arm's observer and pressure transducers; "
                              "use it with --actuators hydraulic, or pick another --controller")
        residual = est.pressure_pa - plant.model_pressure_pa
        if self.slow is None:
            self.slow = residual.copy()
        if inp.dt_s != self._alpha_dt:  # the filter factor of the sampling period, recomputed when it changes
            self._alpha_dt, self._alpha = inp.dt_s, 1.0 - math.exp(-self.highpass_radps * inp.dt_s)
        self.slow = self.slow + self._alpha * (residual - self.slow)
        reach = np.minimum(np.maximum(2.0 - plant.oil_radps * plant.valve_lag_s, 0.0), 1.0)
        k_ce = reach * plant.capacitance * np.maximum(2.0 * self.zeta * plant.oil_radps - plant.friction_per_s, 0.0)
        error = inp.q_ref - est.q
        error = np.sign(error) * np.maximum(np.abs(error) - self.tolerance, 0.0)
        if self.lead_s > 0:
            if self.last_ref is not None:
                raw = (inp.qd_ref - self.last_ref) / inp.dt_s
                self.accel = self.accel + (1.0 - math.exp(-inp.dt_s / self.lead_s)) * (raw - self.accel)
            self.last_ref = inp.qd_ref.copy()
            demand = inp.qd_ref + self.lead_s * self.accel + self.kp * error
        else:  # no acceleration feedforward: the same demand without adding a zero term
            demand = inp.qd_ref + self.kp * error
        feedback = inp.to_spool(demand)
        fast = residual - self.slow
        fast = np.sign(fast) * np.maximum(np.abs(fast) - self.pressure_band, 0.0)  # the estimate's noise stays out
        self.damping_spool = -k_ce * fast / plant.flow_gain
        return feedback + self.damping_spool

    def hold_spool(self, inp: ControlInput) -> np.ndarray:
        """A held joint keeps its active damping: at rest is where an undamped oil column rings longest."""
        return inp.to_spool(np.zeros(self.n)) + self.damping_spool

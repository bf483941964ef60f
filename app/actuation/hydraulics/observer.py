"""Joint state observer: an extended Kalman filter whose process model is the valve-flow equation.

State per chain joint: angle theta [rad], speed omega [rad/s] and load pressure P_L (kept as P_L / P_s):

    theta' = omega
    omega' = ABA(theta, omega, tau),  tau = j A P_L - b omega          (the arm's coupled mechanics, pinocchio)
    P_L'   = 4 beta / V_t (Q_L(x_v, P_L) - j A omega - C_t P_L)        (Merritt's flow continuity, A.3)

with Q_L = k_v x_v sqrt((P_s - sign(x_v) P_L) / P_s) the valve's flow at the spool x_v the valve reports
(proportional valves with on-board electronics feed their spool position back), j the coupling ratio and A the
displacement. The mean is integrated over each control period in ``substeps`` semi-implicit Euler steps; the
covariance through the per-joint linearisation (inertia (M^-1)_ii, the valve's flow-pressure slope). Two
measurements per joint correct it: the 10-bit encoder angle (variance lsb^2 (1/12 + jitter^2)) and the
transducers' P_L. The result is a speed estimate that is not a difference of encoder counts and an angle
that moves smoothly between counts, which is what lets position feedback act without hunting.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from app.actuation.hydraulics.models import ActuatorArrays, smooth_sqrt

TAYLOR_SQUARINGS = 3  # the transition matrix is exp(A dt) by a 4th-order Taylor series on dt / 2^3, squared back


class JointObserver:
    """The EKF of n chain joints (see module docstring).

    Args:
        arrays: the drives' constants (k,) (the first n are the chain joints).
        damping: viscous joint friction b (n,) [N m s/rad].
        model: the chain's pinocchio model (its data is private to the observer).
        dt_s: control period [s].
        angle_variance: encoder angle variance [rad^2] (n,) or scalar.
        pressure_variance: P_L reading variance [Pa^2].
        torque_noise: unmodelled joint effort, a fraction of each joint's capacity j A P_s [-].
        flow_noise: valve-flow model error, a fraction of each valve's no-load flow [-].
        substeps: integration steps of the mean per control period.
    """

    def __init__(self, arrays: ActuatorArrays, damping: np.ndarray, model: pin.Model, dt_s: float,
                 angle_variance: float | np.ndarray, pressure_variance: float, torque_noise: float = 0.02,
                 flow_noise: float = 0.02, substeps: int = 5) -> None:
        n = model.nv
        self.n, self.model, self.data = n, model, model.createData()
        self.area, self.stiffness = arrays.area[:n], arrays.stiffness[:n]
        self.flow_gain, self.leakage = arrays.flow_gain[:n], arrays.leakage[:n]
        self.supply, self.relief = arrays.supply[:n], arrays.relief[:n]
        self.damping = np.asarray(damping, dtype=float)[:n]
        self.dt, self.substeps = float(dt_s), int(substeps)
        self.torque_noise, self.flow_noise = float(torque_noise), float(flow_noise)
        self.r_angle = np.broadcast_to(np.asarray(angle_variance, dtype=float), (n,)).copy()
        self.r_pressure = float(pressure_variance) / self.supply**2  # in (P_L / P_s)^2
        self.h = np.zeros((n, 2, 3))
        self.h[:, 0, 0] = self.h[:, 1, 2] = 1.0
        self.reset(np.zeros(n), np.zeros(n))

    def reset(self, q: np.ndarray, pressure: np.ndarray) -> None:
        """At rest at ``q`` [rad] (n,) holding load pressures ``pressure`` [Pa] (n,)."""
        n = self.n
        self.q, self.qd = np.asarray(q, dtype=float).copy(), np.zeros(n)
        self.p = np.asarray(pressure, dtype=float)[:n] / self.supply
        self.cov = np.zeros((n, 3, 3))
        self.cov[:, 0, 0] = self.r_angle
        self.cov[:, 2, 2] = self.r_pressure
        pin.computeMinverse(self.model, self.data, self.q)
        self.inv_inertia = np.diag(self.data.Minv).copy()  # (M^-1)_ii [1/(kg m^2)] at the last estimate
    @property
    def pressure(self) -> np.ndarray:
        """Estimated load pressures P_L [Pa] (n,)."""
        return self.p * self.supply

    def _flow(self, spool: np.ndarray, p: np.ndarray, supply_frac: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Valve flow Q_L [m^3/s] (n,) and its slope dQ_L/d(P_L / P_s) (n,) (<= 0) at normalised pressures p."""
        root, scale = smooth_sqrt(supply_frac - np.sign(spool) * p)
        flow = self.flow_gain * spool * root
        return flow, -0.5 * self.flow_gain * np.abs(spool) * scale

    def update(self, q_meas: np.ndarray, p_meas: np.ndarray, spool: np.ndarray, ratio: np.ndarray,
               supply_pa: np.ndarray) -> None:
        """Advance one control period with the spools (n,) held over it, then correct with the readings:
        encoder angles [rad] (n,) and transducer P_L [Pa] (n,); ``ratio`` (n,) couples actuator and joint."""
        h = self.dt / self.substeps
        joint_area = ratio * self.area  # [m^3/rad]
        frac = supply_pa[:self.n] / self.supply
        q, qd, p = self.q, self.qd, self.p
        for _ in range(self.substeps):
            tau = joint_area * self.supply * p - self.damping * qd
            qd = qd + h * pin.aba(self.model, self.data, q, qd, tau)
            q = q + h * qd
            flow, _ = self._flow(spool, p, frac)
            p = p + h * self.stiffness * (flow - joint_area * qd - self.leakage * self.supply * p) / self.supply
            p = np.minimum(np.maximum(p, -self.relief / self.supply), self.relief / self.supply)
        self.cov = self._propagate(q, spool, p, frac, joint_area)
        self.q, self.qd, self.p = q, qd, p
        self._correct(q_meas, p_meas / self.supply)

    def _propagate(self, q: np.ndarray, spool: np.ndarray, p: np.ndarray, frac: np.ndarray,
                   joint_area: np.ndarray) -> np.ndarray:
        n, dt = self.n, self.dt
        pin.computeMinverse(self.model, self.data, q)
        inv_inertia = self.inv_inertia = np.diag(self.data.Minv).copy()  # (M^-1)_ii (its diagonal is filled)
        _, slope = self._flow(spool, p, frac)
        a = np.zeros((n, 3, 3))
        a[:, 0, 1] = 1.0
        a[:, 1, 1] = -self.damping * inv_inertia
        a[:, 1, 2] = joint_area * self.supply * inv_inertia
        a[:, 2, 1] = -self.stiffness * joint_area / self.supply
        a[:, 2, 2] = self.stiffness * (slope - self.leakage * self.supply) / self.supply
        step = a * (dt / 2**TAYLOR_SQUARINGS)
        f = np.eye(3) + step
        term = step
        for order in (2, 3, 4):
            term = term @ step / order
            f = f + term
        for _ in range(TAYLOR_SQUARINGS):
            f = f @ f
        capacity = joint_area * self.supply
        accel = self.torque_noise * capacity * inv_inertia  # [rad/s^2]
        pressure_rate = self.flow_noise * self.flow_gain * self.stiffness / self.supply  # [1/s]
        noise = np.zeros((n, 3, 3))
        noise[:, 0, 0] = (0.5 * accel * dt * dt) ** 2
        noise[:, 1, 1] = (accel * dt) ** 2
        noise[:, 2, 2] = (pressure_rate * dt) ** 2
        return f @ self.cov @ np.swapaxes(f, 1, 2) + noise

    def _correct(self, q_meas: np.ndarray, p_meas: np.ndarray) -> None:
        cov, hm = self.cov, self.h
        s = hm @ cov @ np.swapaxes(hm, 1, 2)
        s[:, 0, 0] += self.r_angle
        s[:, 1, 1] += self.r_pressure
        gain = cov @ np.swapaxes(hm, 1, 2) @ np.linalg.inv(s)  # (n, 3, 2)
        innovation = np.stack([q_meas - self.q, p_meas - self.p], axis=1)[:, :, None]
        dx = (gain @ innovation)[:, :, 0]
        self.q, self.qd, self.p = self.q + dx[:, 0], self.qd + dx[:, 1], self.p + dx[:, 2]
        cov = (np.eye(3) - gain @ hm) @ cov
        self.cov = 0.5 * (cov + np.swapaxes(cov, 1, 2))

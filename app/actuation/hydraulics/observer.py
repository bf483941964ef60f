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

from app.actuation.hydraulics.models import SQRT_SMOOTHING, ActuatorArrays, smooth_sqrt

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
        # constants of the hot path: the equations of update and _propagate with their fixed factors folded
        self._p_low, self._p_high = -self.relief / self.supply, self.relief / self.supply
        self._leak_supply = self.leakage * self.supply
        self._eye = np.eye(3)
        self._taylor_dt = dt_s / 2**TAYLOR_SQUARINGS  # [s] the series' step
        self._step = np.zeros((n, 3, 3))  # A dt / 2^3, the linearisation's scratch; constant entries set once
        self._step[:, 0, 1] = self._taylor_dt
        self._step_friction = -self.damping * self._taylor_dt  # [-] per (M^-1)_ii
        self._step_leak = -self.stiffness * self.leakage * self._taylor_dt  # [-]
        self._step_valve = self.stiffness / self.supply * self._taylor_dt  # [1 / (m^3/s)] per valve slope
        self._noise = np.zeros((n, 3, 3))  # process noise Q, diagonal; the pressure entry is constant
        self._noise[:, 2, 2] = (self.flow_noise * self.flow_gain * self.stiffness / self.supply * self.dt) ** 2
        self._accel_noise = self.torque_noise * self.supply  # [N m] per unit joint area and (M^-1)_ii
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
        encoder angles [rad] (n,) and transducer P_L [Pa] (n,); ``ratio`` (n,) couples actuator and joint.

        The covariance is propagated as batched 3x3s with the constant entries set once."""
        n, h = self.n, self.dt / self.substeps
        joint_area = ratio * self.area  # [m^3/rad]
        frac = supply_pa[:n] / self.supply
        model, data, damping, smoothing = self.model, self.data, self.damping, SQRT_SMOOTHING**2
        capacity = joint_area * self.supply  # [N m] per unit P_L / P_s
        h_rate = h * self.stiffness / self.supply  # [1/m^3] per substep: P_L / P_s change per oil volume
        side = np.sign(spool)
        valve = h_rate * self.flow_gain * spool  # [-] per substep at no load
        displaced = h_rate * joint_area  # [s/rad] per substep and rad/s
        keep = 1.0 - h_rate * self._leak_supply  # [-] what the leakage leaves of P_L per substep
        q, qd, p = self.q, self.qd, self.p
        low, high = self._p_low, self._p_high
        for _ in range(self.substeps):
            qd = qd + h * pin.aba(model, data, q, qd, capacity * p - damping * qd)
            q = q + h * qd
            u = frac - side * p
            p = keep * p + valve * (u * (u * u + smoothing) ** -0.25) - displaced * qd  # the root of smooth_sqrt
            np.minimum(np.maximum(p, low, out=p), high, out=p)
        self.cov = self._propagate(q, spool, p, frac, joint_area)
        self.q, self.qd, self.p = q, qd, p
        self._correct(q_meas, p_meas / self.supply)

    def _propagate(self, q: np.ndarray, spool: np.ndarray, p: np.ndarray, frac: np.ndarray,
                   joint_area: np.ndarray) -> np.ndarray:
        """P <- F P F^T + Q with F = exp(A dt) (4th-order Taylor on dt / 2^3, squared back), A the per-joint
        linearisation [[0, 1, 0], [0, -b/J, j A P_s/J], [0, -4 beta j A/(V_t P_s), 4 beta (dQ/dp - C_t P_s)/(V_t P_s)]]
        (J = 1/(M^-1)_ii): built straight into A dt / 2^3, whose constant entries are set at construction."""
        pin.computeMinverse(self.model, self.data, q)
        inv_inertia = self.inv_inertia = self.data.Minv.diagonal().copy()  # (M^-1)_ii (its diagonal is filled)
        _, slope = self._flow(spool, p, frac)
        capacity = joint_area * self.supply  # [N m] per unit P_L / P_s
        step = self._step
        step[:, 1, 1] = self._step_friction * inv_inertia
        step[:, 1, 2] = capacity * inv_inertia * self._taylor_dt
        step[:, 2, 1] = -self._step_valve * joint_area
        step[:, 2, 2] = self._step_valve * slope + self._step_leak
        term = step
        f = self._eye + step
        for order in (2, 3, 4):
            term = term @ step / order
            f += term
        for _ in range(TAYLOR_SQUARINGS):
            f = f @ f
        dt = self.dt
        accel = self._accel_noise * joint_area * inv_inertia  # [rad/s^2]
        noise = self._noise
        noise[:, 0, 0] = (0.5 * dt * dt * accel) ** 2
        noise[:, 1, 1] = (dt * accel) ** 2
        return f @ self.cov @ np.swapaxes(f, 1, 2) + noise

    def _correct(self, q_meas: np.ndarray, p_meas: np.ndarray) -> None:
        """The Kalman update with H selecting the angle and the pressure: S = H P H^T + R is a 2x2 per joint,
        inverted in closed form; K = P H^T S^-1 and P <- P - K H P, symmetrised."""
        cov = self.cov
        col_q, col_p = cov[:, :, 0], cov[:, :, 2]  # (n, 3) the columns P H^T
        s_qq = col_q[:, 0] + self.r_angle
        s_pp = col_p[:, 2] + self.r_pressure
        s_qp = col_p[:, 0]  # = P[0, 2] (P is symmetric)
        s_pq = col_q[:, 2]
        inv_det = 1.0 / (s_qq * s_pp - s_qp * s_pq)
        gain_q = (col_q * s_pp[:, None] - col_p * s_pq[:, None]) * inv_det[:, None]  # (n, 3) K's angle column
        gain_p = (col_p * s_qq[:, None] - col_q * s_qp[:, None]) * inv_det[:, None]  # (n, 3) K's pressure column
        dx = gain_q * (q_meas - self.q)[:, None] + gain_p * (p_meas - self.p)[:, None]
        self.q, self.qd, self.p = self.q + dx[:, 0], self.qd + dx[:, 1], self.p + dx[:, 2]
        cov = cov - gain_q[:, :, None] * cov[:, None, 0, :] - gain_p[:, :, None] * cov[:, None, 2, :]
        self.cov = 0.5 * (cov + np.swapaxes(cov, 1, 2))

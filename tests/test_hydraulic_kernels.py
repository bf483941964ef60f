"""The hydraulic backend's per-step kernels are the equations their docstrings write out: the plain-float oil step,
the supply node and the joint observer checked against the same equations as matrix and array expressions."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from app.actuation.hydraulics import MODELS, Drives, arm_drives, load_config
from app.actuation.hydraulics.models import SQRT_SMOOTHING
from app.actuation.hydraulics.observer import TAYLOR_SQUARINGS, JointObserver
from app.actuation.hydraulics.supply import Supply, SupplySpec
from app.robot.robot_model import RobotModel
from tests.conftest import HMM_URDF

CONFIG = load_config()
ROUNDING = 1e-12  # [-] relative: the kernels may differ from the array expressions by floating-point rounding only


@pytest.fixture(scope="module")
def arm() -> tuple[RobotModel, Drives]:
    robot = RobotModel(HMM_URDF, "tool")
    lower, upper = np.append(robot.lower, 0.0), np.append(robot.upper, 0.1)
    return robot, Drives(arm_drives(CONFIG, robot, True), "full", lower, upper, SupplySpec.from_config(CONFIG))


def merritt_step(arrays, spool: np.ndarray, p: np.ndarray, speed: np.ndarray, frac: float, dt: float) -> np.ndarray:
    """A.3 advanced linearly implicitly: P += dt f / (1 - dt df/dP), f = 4 beta / V_t (Q_L - A v - C_t P_L),
    Q_L = k_v x_v sqrt(frac - sign(x_v) P_L / P_s) (smoothed at 0), then |P_L| <= relief."""
    u = frac - np.sign(spool) * p / arrays.supply
    scale = (u * u + SQRT_SMOOTHING**2) ** -0.25
    f = arrays.stiffness * (arrays.flow_gain * spool * u * scale - arrays.area * speed - arrays.leakage * p)
    df_dp = -arrays.stiffness * (0.5 * arrays.flow_gain * np.abs(spool) * scale / arrays.supply + arrays.leakage)
    return np.clip(p + dt * f / (1.0 - dt * df_dp), -arrays.relief, arrays.relief)


def test_full_model_step_is_the_linearly_implicit_merritt_update_also_at_the_relief_valves(arm) -> None:
    _, drives = arm
    rng = np.random.default_rng(3)
    model = MODELS.get("full")(drives.arrays)
    supply = drives.arrays.supply
    for trial in range(20):
        p = rng.uniform(-1.3, 1.3, supply.size) * supply  # some beyond the relief valves' 1.15 P_s
        spool = rng.uniform(-1.0, 1.0, supply.size) * (trial % 4 != 0)  # every fourth trial: closed valves
        speed = rng.normal(0.0, 0.5, supply.size)
        model.reset(p)
        model.set_spool(spool)
        model.set_supply(supply[0] * rng.uniform(0.5, 1.0))
        want = merritt_step(drives.arrays, spool, p, speed, model.supply_frac, 1e-3)
        assert model.step(speed, 1e-3) == pytest.approx(drives.arrays.area * want, rel=ROUNDING, abs=1e-9)
        assert model.pressure == pytest.approx(want, rel=ROUNDING, abs=1e-6)
    assert np.abs(model.pressure).max() <= drives.arrays.relief.max()


def test_supply_demand_is_the_valves_orifice_flows_and_a_sagging_supply_balances_the_pump() -> None:
    spec = SupplySpec.from_config(CONFIG)
    gain = np.array([8e-4, 6e-4, 4e-4, 2e-4])  # [m^3/s] no-load flows; the pump gives 8.3e-4
    load = np.array([0.5, -0.3, 0.9, 0.0]) * spec.pressure_pa
    spool = np.array([0.2, -0.1, 0.0, 0.05])
    supply = Supply(spec, gain)
    supply.step(spool.tolist(), load.tolist(), 1e-3)
    drop = np.maximum(spec.pressure_pa - np.sign(spool) * load, 0.0)
    orifice = gain * np.abs(spool) * np.sqrt(drop / spec.pressure_pa)
    assert supply.pressure == spec.pressure_pa and supply.demand == pytest.approx(orifice.sum(), rel=ROUNDING)
    wide = np.array([1.0, -1.0, 1.0, 1.0])  # together they ask more than the pump gives: the supply sags
    p0 = supply.pressure
    p = supply.step(wide.tolist(), load.tolist(), 1e-3)
    assert p < p0 and supply.pump_flow == spec.pump_max_flow_m3ps
    demand = (gain * np.sqrt(np.maximum(p - np.sign(wide) * load, 0.0) / spec.pressure_pa)).sum()
    residual = spec.line_volume_m3 / spec.bulk_modulus_pa / 1e-3 * (p - p0) + demand - spec.pump_max_flow_m3ps
    assert abs(residual) < 1e-9 * spec.pump_max_flow_m3ps  # C dP/dt = Q_pump - sum |Q_L|, implicitly, converged


def textbook_ekf(obs: JointObserver, q_meas, p_meas, spool, ratio, supply_pa) -> tuple[np.ndarray, ...]:
    """The observer's documented filter with matrix products: mean by semi-implicit Euler substeps (ABA), F by the
    Taylor series squared back, P <- F P F^T + Q, K = P H^T (H P H^T + R)^-1, P <- (I - K H) P symmetrised."""
    model, data, n = obs.model, obs.model.createData(), obs.n
    h, joint_area, frac = obs.dt / obs.substeps, ratio * obs.area, supply_pa[:n] / obs.supply
    q, qd, p = obs.q.copy(), obs.qd.copy(), obs.p.copy()
    for _ in range(obs.substeps):
        qd = qd + h * pin.aba(model, data, q, qd, joint_area * obs.supply * p - obs.damping * qd)
        q = q + h * qd
        u = frac - np.sign(spool) * p
        root = u * (u * u + SQRT_SMOOTHING**2) ** -0.25
        p = np.clip(p + h * obs.stiffness * (obs.flow_gain * spool * root - joint_area * qd
                                             - obs.leakage * obs.supply * p) / obs.supply, obs._p_low, obs._p_high)
    pin.computeMinverse(model, data, q)
    inv_j = np.diag(data.Minv)
    u = frac - np.sign(spool) * p
    slope = -0.5 * obs.flow_gain * np.abs(spool) * (u * u + SQRT_SMOOTHING**2) ** -0.25
    a = np.zeros((n, 3, 3))
    a[:, 0, 1] = 1.0
    a[:, 1, 1] = -obs.damping * inv_j
    a[:, 1, 2] = joint_area * obs.supply * inv_j
    a[:, 2, 1] = -obs.stiffness * joint_area / obs.supply
    a[:, 2, 2] = obs.stiffness * (slope - obs.leakage * obs.supply) / obs.supply
    step = a * obs.dt / 2**TAYLOR_SQUARINGS
    f = np.eye(3) + step + step @ step / 2 + step @ step @ step / 6 + step @ step @ step @ step / 24
    for _ in range(TAYLOR_SQUARINGS):
        f = f @ f
    accel = obs.torque_noise * joint_area * obs.supply * inv_j
    noise = np.zeros((n, 3, 3))
    noise[:, 0, 0], noise[:, 1, 1] = (0.5 * accel * obs.dt**2) ** 2, (accel * obs.dt) ** 2
    noise[:, 2, 2] = (obs.flow_noise * obs.flow_gain * obs.stiffness / obs.supply * obs.dt) ** 2
    cov = f @ obs.cov @ np.swapaxes(f, 1, 2) + noise
    hm = np.zeros((n, 2, 3))
    hm[:, 0, 0] = hm[:, 1, 2] = 1.0
    r = np.zeros((n, 2, 2))
    r[:, 0, 0], r[:, 1, 1] = obs.r_angle, obs.r_pressure
    gain = cov @ np.swapaxes(hm, 1, 2) @ np.linalg.inv(hm @ cov @ np.swapaxes(hm, 1, 2) + r)
    x = np.stack([q, qd, p], axis=1)
    x = x + (gain @ (np.stack([q_meas, p_meas / obs.supply], axis=1) - np.stack([q, p], axis=1))[:, :, None])[:, :, 0]
    cov = (np.eye(3) - gain @ hm) @ cov
    return x[:, 0], x[:, 1], x[:, 2], 0.5 * (cov + np.swapaxes(cov, 1, 2))


def test_observer_update_is_the_textbook_extended_kalman_step(arm) -> None:
    robot, drives = arm
    n, rng = robot.n, np.random.default_rng(5)
    obs = JointObserver(drives.arrays, drives.damping, robot.model, 1.0 / 200.0, (2 * np.pi / 1024) ** 2 / 3,
                        4e8, 0.02, 0.02, 5)
    obs.reset(robot.home, 0.3 * drives.arrays.supply[:n])
    supply = drives.arrays.supply
    for _ in range(10):
        spool, ratio = rng.uniform(-0.5, 0.5, n), drives.ratio[:n]
        q_meas = obs.q + rng.normal(0.0, 0.003, n)
        p_meas = obs.pressure + rng.normal(0.0, 2e5, n)
        want = textbook_ekf(obs, q_meas, p_meas, spool, ratio, supply)
        obs.update(q_meas, p_meas, spool, ratio, supply)
        for got, ref in zip((obs.q, obs.qd, obs.p, obs.cov), want, strict=True):
            assert got == pytest.approx(ref, rel=1e-9, abs=1e-12 * np.abs(ref).max())
    assert np.all(np.linalg.eigvalsh(obs.cov) > 0)  # the covariance stays positive definite

"""Quantities every resolver and the safety layer derive from the world-frame geometric Jacobian alone.

The kinematic Hessian needs no robot model: for the tool-origin Jacobian in world axes (pinocchio's
LOCAL_WORLD_ALIGNED) with columns ``J_i = [v_i; w_i]`` (revolute: ``v_i = z_i x (p_tool - p_i)``,
``w_i = z_i``; prismatic: ``v_i = z_i``, ``w_i = 0``), the derivative of column i by joint k is
``dJ_i/dq_k = [w_k x v_i; w_k x w_i]`` for k <= i and ``[w_i x v_k; 0]`` for k > i
(Haviland & Corke, "Manipulator Differential Kinematics, Part I", IEEE RAM 2023, eq. for H).
"""

from __future__ import annotations

import numpy as np

TASK_DIM = 6  # m: a full tool twist [m/s] x3, [rad/s] x3


def hessian(jac: np.ndarray) -> np.ndarray:
    """Kinematic Hessian H, shape (6, n, n), H[:, i, k] = dJ[:, i]/dq_k, from the Jacobian (6, n) alone."""
    n = jac.shape[1]
    lin, ang = jac[:3].T, jac[3:].T  # (n, 3) each
    cross_lin = np.cross(ang[:, None, :], lin[None, :, :])  # (n, n, 3): [a, b] = w_a x v_b
    cross_ang = np.cross(ang[:, None, :], ang[None, :, :])  # (n, n, 3): [a, b] = w_a x w_b
    lower = np.tri(n, dtype=bool)  # [i, k] True where k <= i
    out = np.empty((6, n, n))
    out[:3] = np.where(lower[..., None], cross_lin.transpose(1, 0, 2), cross_lin).transpose(2, 0, 1)
    out[3:] = np.where(lower[..., None], cross_ang.transpose(1, 0, 2), 0.0).transpose(2, 0, 1)
    return out


def jacobian_rate(jac: np.ndarray, qd: np.ndarray, hess: np.ndarray | None = None) -> np.ndarray:
    """dJ/dt (6, n) along joint velocities ``qd`` (n,) [rad/s]: sum_k H[:, :, k] qd_k."""
    return (hessian(jac) if hess is None else hess) @ qd


def manipulability(jac: np.ndarray) -> float:
    """Yoshikawa's measure w = sqrt(det(J J^T)) (1985); 0 at a singularity. Mixed units ([m] rows, [rad] rows)."""
    return float(np.sqrt(max(np.linalg.det(jac @ jac.T), 0.0)))


def manipulability_gradient(jac: np.ndarray, hess: np.ndarray | None = None) -> tuple[float, np.ndarray]:
    """w and dw/dq (n,): dw/dq_k = w * sum((J J^T)^-1 J * H_k) (Haviland & Corke 2023); zeros when w = 0."""
    hess = hessian(jac) if hess is None else hess
    gram = jac @ jac.T  # (6, 6)
    det = float(np.linalg.det(gram))
    if not det > 0.0:
        return 0.0, np.zeros(jac.shape[1])
    w = float(np.sqrt(det))
    pinv_t = np.linalg.solve(gram, jac)  # (6, n) = (J J^T)^-1 J
    return w, w * np.einsum("ab,abk->k", pinv_t, hess)


def limit_cost_gradient(q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """dH/dq (n,) [1/rad] of Chan & Dubey's per-joint cost H = (q_max - q_min)^2 / (4 (q_max - q) (q - q_min))
    (1 mid-range, infinite at a limit; IEEE Trans. Robotics and Automation 11(2), 1995, eq. 13):
    span^2 (2q - q_max - q_min) / (4 (q_max - q)^2 (q - q_min)^2). ``q`` [rad] inside the limits."""
    span = upper - lower
    return span * span * (2.0 * q - upper - lower) / (4.0 * (upper - q) ** 2 * (q - lower) ** 2)


def limit_distance(q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Distance of each joint to its nearer limit as a fraction of half its range, shape (..., n): 1 mid-range,
    0 at a limit, negative past it."""
    half = 0.5 * (upper - lower)
    return 1.0 - np.abs(q - 0.5 * (upper + lower)) / half

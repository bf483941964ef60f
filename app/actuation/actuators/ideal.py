"""Ideal actuators: every joint tracks its velocity reference exactly, one physics step after the command.

Each physics step applies the inverse-dynamics torque (pinocchio RNEA on the same URDF as PyBullet)
that brings every joint from its measured speed to its reference in one step, plus a position term
that removes drift against loads the model does not know (a held payload, a pushed chain):
``tau = RNEA(q, qd, (qd_ref + k (q_ref - q) - qd) / dt)`` with ``q_ref`` integrated from ``qd_ref``,
``k = position_gain_per_s`` and ``|q_ref - q|`` capped at ``max_lag_rad`` (no wind-up against an obstacle).
In free space the next measured speed equals the reference to round-off. Efforts are bounded by
``effort_scale`` times the URDF effort limits; the fingers move at ``gripper.speed_mps`` with at most
``gripper.force_n`` [N].
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from app.actuation.actuators.base import Actuator, GripperDrive, JointCommand
from app.core.config import SessionConfig
from app.core.settings import resolve_config
from app.robot.physics import Sim


class IdealActuators(Actuator):
    """Deadbeat inverse-dynamics velocity servo on every joint (see module docstring)."""

    name = "ideal"

    def __init__(self, effort_scale: float = 100.0, gripper: GripperDrive | None = None,
                 position_gain_per_s: float = 20.0, max_lag_rad: float = 0.05) -> None:
        self.effort_scale = effort_scale
        self.gripper = gripper or GripperDrive()
        self.position_gain_per_s = position_gain_per_s
        self.max_lag_rad = max_lag_rad

    @classmethod
    def from_session(cls, cfg: SessionConfig) -> IdealActuators:
        """Build for a session (the backend has no settings: ``cfg.actuator_config`` must be None)."""
        resolve_config("actuator backend", cls.name, None, cfg.actuator_config)
        return cls()

    def attach(self, sim: Sim) -> None:
        self.model = sim.robot.full_model
        self.data = self.model.createData()
        self.chain = sim.chain_in_full
        self.fingers = sim.fingers_in_full
        self.qd_ref = np.zeros(self.model.nv)  # (nq,) [rad/s, m/s], full-model order
        self.bound = self.model.effortLimit * self.effort_scale
        self.bound[self.fingers] = self.gripper.force_n
        self.tau = np.zeros(self.model.nv)
        self.q_ref = sim.joint_state().q  # (n,) [rad] chain position reference, integrated from qd_ref

    def command(self, cmd: JointCommand) -> None:
        self.qd_ref[self.chain] = cmd.qd
        self.qd_ref[self.fingers] = cmd.gripper * self.gripper.speed_mps

    def before_step(self, sim: Sim) -> None:
        q, qd = sim.full_state()
        q_chain = q[self.chain]
        self.q_ref = np.clip(self.q_ref + self.qd_ref[self.chain] * sim.dt_s,
                             q_chain - self.max_lag_rad, q_chain + self.max_lag_rad)
        target = self.qd_ref.copy()
        target[self.chain] += self.position_gain_per_s * (self.q_ref - q_chain)
        tau = pin.rnea(self.model, self.data, q, qd, (target - qd) / sim.dt_s)
        self.tau = np.minimum(np.maximum(tau, -self.bound), self.bound)
        sim.set_full_torques(self.tau)

    def telemetry(self) -> dict[str, np.ndarray]:
        return {"joints/torque": self.tau[self.chain]}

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
        self._neg_bound = -self.bound
        self.tau = np.zeros(self.model.nv)
        self.q_ref = sim.joint_state().q  # (n,) [rad] chain position reference, integrated from qd_ref
        # the per-step path works on plain floats (see before_step): the chain's indices and references as lists
        self._chain_list = self.chain.tolist()
        self._qd_ref = self.qd_ref.tolist()
        self._state_ids = (sim.arm_id, sim.full_ids)

    def command(self, cmd: JointCommand) -> None:
        self.qd_ref[self.chain] = cmd.qd
        self.qd_ref[self.fingers] = cmd.gripper * self.gripper.speed_mps
        self._qd_ref = self.qd_ref.tolist()

    def before_step(self, sim: Sim) -> None:
        # plain floats element by element: on nine joints the fixed cost of numpy calls is most of the work, and
        # the arithmetic (each operation rounded once, in the same order) is the vectorised version's to the bit
        states = sim.client.getJointStates(*self._state_ids)
        q = [s[0] for s in states]
        qd = [s[1] for s in states]
        accel = [(r - v) / sim.dt_s for r, v in zip(self._qd_ref, qd, strict=True)]
        q_ref, dt, lag, gain, qd_ref = self._q_ref, sim.dt_s, self.max_lag_rad, self.position_gain_per_s, self._qd_ref
        for i, j in enumerate(self._chain_list):  # q_ref integrated from qd_ref, at most max_lag_rad from q
            now = q[j]
            ref = q_ref[i] + qd_ref[j] * dt
            low, high = now - lag, now + lag
            ref = high if ref > high else low if ref < low else ref
            q_ref[i] = ref
            accel[j] = (qd_ref[j] + gain * (ref - now) - qd[j]) / dt
        tau = pin.rnea(self.model, self.data, np.array(q), np.array(qd), np.array(accel))
        self.tau = np.minimum(np.maximum(tau, self._neg_bound), self.bound)  # a new array: telemetry keeps the old
        sim.set_full_torques(self.tau)

    @property
    def q_ref(self) -> np.ndarray:
        """The chain's position reference [rad] (n,), integrated from the commanded speeds."""
        return np.array(self._q_ref)

    @q_ref.setter
    def q_ref(self, value: np.ndarray) -> None:
        self._q_ref = np.asarray(value, dtype=float).tolist()

    def telemetry(self) -> dict[str, np.ndarray]:
        return {"joints/torque": self.tau[self.chain]}

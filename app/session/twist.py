"""Command -> joint velocities: the loop's resolve stage.

A twist command is scaled to physical units (``OperatorCommand.physical_twist``), turned from the tool frame
into world axes when it is given in the tool frame, solved by the redundancy resolver and limited by the
safety layer. A joint jog scales each joint's speed limit; a joint-position command servos toward its
targets at ``POSITION_GAIN`` within the speed limits. A disabled command asks for zero. Every path ends in
the safety layer. In twist mode an optional ``shape`` (the loop's aid stage, app/session/aids.py) reshapes the
world twist before the resolver solves it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from app.control.resolvers import Resolver, ResolverInput
from app.control.safety import SafetyLayer, SafetyResult
from app.core.command import Frame, Mode, OperatorCommand
from app.core.config import SessionConfig
from app.core.errors import CommandError
from app.robot.robot_model import RobotModel

POSITION_GAIN = 5.0  # [1/s] joint-position mode servo for the velocity interface: qd = gain * (target - q)


def make_safety(robot: RobotModel, cfg: SessionConfig) -> SafetyLayer:
    """The session's safety layer for ``robot`` (margin and singularity thresholds: ``cfg.safety``)."""
    return SafetyLayer(robot.lower, robot.upper, robot.velocity_limit, margin_rad=cfg.safety.limit_margin_rad,
                       sigma_slow=cfg.safety.sigma_slow, sigma_stop=cfg.safety.sigma_stop)


def per_joint(values: tuple[float, ...] | None, what: str, n: int) -> np.ndarray:
    """``values`` as an (n,) array; CommandError when the command does not have one value per joint."""
    arr = np.asarray(values, dtype=float)
    if arr.shape != (n,):
        raise CommandError(f"{what} has {arr.size} values; this arm has {n} joints")
    return arr


def resolve(cmd: OperatorCommand, q: np.ndarray, rotation: np.ndarray, jac: np.ndarray, robot: RobotModel,
            resolver: Resolver, safety: SafetyLayer, cfg: SessionConfig,
            shape: Callable[[np.ndarray], np.ndarray] | None = None) -> tuple[SafetyResult, int, np.ndarray]:
    """Joint velocities for ``cmd`` at joint angles ``q`` [rad] (n,), tool ``rotation`` (3, 3) and Jacobian
    ``jac`` (6, n); returns (safety result, resolver candidate or -1, commanded world twist (6,), after
    ``shape``)."""
    dt = cfg.loop_dt_s
    if not cmd.enable:
        return safety.filter(np.zeros(robot.n), q, dt, jac), -1, np.zeros(6)
    if cmd.mode is Mode.TWIST:
        dx = cmd.physical_twist(cfg.max_linear_mps, cfg.max_angular_radps)
        if cmd.frame is Frame.TOOL:  # tool-frame twist -> world axes
            dx = np.concatenate([rotation @ dx[:3], rotation @ dx[3:]])
        if shape is not None:
            dx = shape(dx)
        problem = ResolverInput(jac, dx, q, robot.lower, robot.upper, robot.velocity_limit, dt)
        result, candidate = safety.resolve(resolver, problem)
        return result, candidate, dx
    if cmd.mode is Mode.JOINT_JOG:
        qd = per_joint(cmd.jog, "jog", robot.n) * robot.velocity_limit * cmd.speed_scale
    else:
        qd = POSITION_GAIN * (per_joint(cmd.joint_targets, "joint_targets", robot.n) - q)
        qd = np.clip(qd, -robot.velocity_limit * cmd.speed_scale, robot.velocity_limit * cmd.speed_scale)
    return safety.filter(qd, q, dt, jac), -1, np.zeros(6)

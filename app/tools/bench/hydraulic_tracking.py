"""Tool tracking through the hydraulic backend, tick by tick (issue 14's goal table), as reusable measurements.

Every figure uses the tool's motion over each 10 ms control tick (pose differences of the observation, what
an operator sees), normalised by ``max_linear_mps`` / ``max_angular_radps``:

- :func:`single_axis`: pure single-axis twists at half scale, each axis and sign, at random poses near home;
  per-tick off-axis over on-axis motion and the speed ripple (RMS of the along-axis speed about its mean over
  the commanded speed), both over the ticks later than ``settle_s`` after each command change. A command
  changes when the operator's twist does, and also when the resolver's joint speeds jump (the seed resolver
  switching the joint it locks can step a joint by ~45 % of its speed limit in one tick, which no hydraulic
  joint follows: ``JOINT_STEP``);
- :func:`stop_step`: a command step to zero after steady motion: the tool's overshoot past where it comes to
  rest (a fraction of its stopping travel) and the time until it stays within 1 mm of that point;
- :func:`rest_drift`: valves holding, no command: the tool's drift [m];
- :func:`saturated_cosine`: a fast twist whose joint flows exceed the pump: the mean cosine between the
  commanded and the achieved twist over the settled ticks, and the flow-sharing factor.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from app.actuation.actuators.config import HydraulicConfig
from app.core.command import OperatorCommand
from app.core.config import SessionConfig
from app.core.observation import Observation
from app.session.loop import Session
from drivers.base import Driver, Health, HealthState

JOINT_STEP = 0.05  # a joint-space command change: some joint's resolved speed jumps by this x its limit in a tick
POSE_SPREAD_RAD = 0.35  # random poses: home + U(-0.35, 0.35) per joint, kept 0.3 rad inside the limits
STOP_BAND_M = 1e-3  # [m] settling band of the stop step


class HeldTwist(Driver):
    """A driver whose command is set by the benchmark (a stick held at ``twist``; ``enable`` the dead-man)."""

    name = "held_twist"

    def __init__(self) -> None:
        self.twist: tuple[float, ...] = (0.0,) * 6
        self.enable = False

    def connect(self) -> None:
        """Nothing to open."""

    def disconnect(self) -> None:
        """Nothing to close."""

    @property
    def health(self) -> Health:
        return Health(HealthState.OK)

    def poll(self, now_s: float, obs: Observation | None) -> OperatorCommand | None:
        return OperatorCommand(timestamp_s=now_s, enable=self.enable, twist=self.twist)


def open_session(controller: str, config: Path | None = None, **fields: float) -> Session:
    """A headless hydraulic session on the empty world driven by a :class:`HeldTwist`."""
    settings = None if config is None else HydraulicConfig(config_path=config)
    cfg = SessionConfig(actuators="hydraulic", controller=controller, duration_s=None, actuator_config=settings,
                        **fields)
    return Session(cfg, driver=HeldTwist())


def random_poses(session: Session, count: int, seed: int = 7) -> list[np.ndarray]:
    """``count`` reproducible poses near home (see POSE_SPREAD_RAD)."""
    r, rng = session.robot, np.random.default_rng(seed)
    return [np.clip(r.home + rng.uniform(-POSE_SPREAD_RAD, POSE_SPREAD_RAD, r.n), r.lower + 0.3, r.upper - 0.3)
            for _ in range(count)]


def _norm(session: Session) -> np.ndarray:
    cfg = session.cfg
    return 1.0 / np.array([cfg.max_linear_mps] * 3 + [cfg.max_angular_radps] * 3)


def hold(session: Session, twist: tuple[float, ...], seconds: float) -> np.ndarray:
    """Command ``twist`` (normalised) for ``seconds``; the tool's per-tick twist (T, 6), normalised."""
    return hold_settled(session, twist, seconds, 0.0)[0]


def hold_settled(session: Session, twist: tuple[float, ...], seconds: float,
                 settle_s: float) -> tuple[np.ndarray, np.ndarray]:
    """As :func:`hold`, and which ticks (T,) are later than ``settle_s`` after the start and after every
    joint-space command change (``JOINT_STEP``)."""
    drv: HeldTwist = session.driver  # type: ignore[assignment]
    drv.twist, drv.enable = tuple(twist), any(v != 0.0 for v in twist)
    scale, dt = _norm(session), session.cfg.loop_dt_s
    inv_limit = 1.0 / session.robot.velocity_limit
    skip, since = round(settle_s / dt), 0
    obs = session.observation
    out, settled = [], []
    last = None
    for _ in range(round(seconds / dt)):
        p0, r0 = obs.tool_position.copy(), obs.tool_rotation.copy()
        obs = session.tick()
        qd = session.actuator.command_qd.copy()  # the resolver's joint speeds of this tick [rad/s]
        out.append(np.concatenate([obs.tool_position - p0, pin.log3(obs.tool_rotation @ r0.T)]) / dt * scale)
        since += 1
        if qd is not None and last is not None and float(np.max(np.abs(qd - last) * inv_limit)) > JOINT_STEP:
            since = 0
        last = qd
        settled.append(since > skip)
    return np.array(out), np.array(settled)


@dataclass
class AxisResult:
    """Pooled single-axis figures and one entry per command (pose, axis, sign)."""

    off_axis: float
    ripple: float
    per_command_off_axis: list[float] = field(default_factory=list)
    per_command_ripple: list[float] = field(default_factory=list)
    traces: list[np.ndarray] = field(default_factory=list)


def single_axis(session: Session, poses: int = 10, seconds: float = 2.0, settle_s: float = 0.5,
                speed: float = 0.5, axes: tuple[int, ...] = tuple(range(6)), keep: bool = False) -> AxisResult:
    """Each axis and sign at ``speed`` (normalised) for ``seconds`` at ``poses`` random poses."""
    across_sum = along_sum = 0.0
    res = AxisResult(0.0, 0.0)
    ripple_sq = []
    for q0 in random_poses(session, poses):
        session.teleport(q0)
        for axis in axes:
            for sign in (1.0, -1.0):
                twist = np.zeros(6)
                twist[axis] = sign * speed
                got, settled = hold_settled(session, tuple(twist), seconds, settle_s)
                if keep:
                    res.traces.append(got)
                u = twist / speed
                along = got[settled] @ u
                across = np.linalg.norm(got[settled] - along[:, None] * u, axis=1)
                across_sum, along_sum = across_sum + across.sum(), along_sum + along.clip(min=0).sum()
                res.per_command_off_axis.append(float(across.sum() / max(along.sum(), 1e-12)))
                if along.size:
                    res.per_command_ripple.append(float(np.std(along) / speed))
                    ripple_sq.append(np.var(along) / speed**2)
    res.off_axis = float(across_sum / along_sum)
    res.ripple = float(np.sqrt(np.mean(ripple_sq)))
    return res


def stop_step(session: Session, poses: int = 3, speed: float = 0.5, move_s: float = 1.5,
              after_s: float = 1.0) -> tuple[float, float]:
    """Worst (overshoot fraction, settling time [s]) of stopping after linear x, y, z moves at ``poses``."""
    worst_over, worst_settle = 0.0, 0.0
    dt = session.cfg.loop_dt_s
    for q0 in random_poses(session, poses, seed=11):
        for axis in range(3):
            session.teleport(q0)
            twist = np.zeros(6)
            twist[axis] = speed
            hold(session, tuple(twist), move_s)
            start = session.observation.tool_position.copy()
            path = [start]
            drv: HeldTwist = session.driver  # type: ignore[assignment]
            drv.twist, drv.enable = (0.0,) * 6, True
            for _ in range(round(after_s / dt)):
                path.append(session.tick().tool_position.copy())
            path = np.array(path)
            rest = path[-1]
            travel = (path - start)[:, axis]
            final = travel[-1]
            over = (travel.max() - final) / final if final > 1e-6 else 0.0
            outside = np.flatnonzero(np.linalg.norm(path - rest, axis=1) > STOP_BAND_M)
            settle = (outside[-1] + 1) * dt if outside.size else 0.0
            worst_over, worst_settle = max(worst_over, over), max(worst_settle, settle)
    return float(worst_over), float(worst_settle)


def rest_drift(session: Session, seconds: float = 2.0) -> tuple[float, float]:
    """Tool drift [m] and the largest joint move [rad] over ``seconds`` with no command, from home."""
    session.teleport(session.robot.home)
    p0, q0 = session.observation.tool_position.copy(), session.sim.joint_state().q.copy()
    hold(session, (0.0,) * 6, seconds)
    obs = session.observation
    return float(np.linalg.norm(obs.tool_position - p0)), float(np.abs(obs.q - q0).max())


def saturated_cosine(session: Session, twist: tuple[float, ...] = (0.7, -0.4, 0.5, 0.0, 0.0, 0.0),
                     seconds: float = 1.5, settle_s: float = 0.5) -> tuple[float, float, list[str]]:
    """(mean cosine, least flow-sharing factor, event kinds) for a fast ``twist`` from home."""
    session.teleport(session.robot.home)
    skip = round(settle_s / session.cfg.loop_dt_s)
    drv: HeldTwist = session.driver  # type: ignore[assignment]
    drv.twist, drv.enable = tuple(twist), True
    scale, dt = _norm(session), session.cfg.loop_dt_s
    command = np.asarray(twist) / np.linalg.norm(twist)
    cosines, shares = [], []
    obs = session.observation
    for i in range(round(seconds / dt)):
        p0, r0 = obs.tool_position.copy(), obs.tool_rotation.copy()
        obs = session.tick()
        got = np.concatenate([obs.tool_position - p0, pin.log3(obs.tool_rotation @ r0.T)]) / dt * scale
        shares.append(float(session.actuator.share_scale))
        if i >= skip:
            cosines.append(float(got @ command / max(np.linalg.norm(got), 1e-12)))
    kinds = [e["kind"] for e in session.metrics.events]
    return float(np.mean(cosines)), float(min(shares)), kinds

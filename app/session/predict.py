"""Predictive display (``--aids predict``): a ghost arm at the pose the operator's newest command will have
reached once it arrives and acts (docs/operator-aids.md).

Under delay the command acting now was read ``latency`` ago, and the operator has sent more since: they are in
flight. Each tick the hook resolves the operator's newest command (``TickContext.operator_command``, before any
link) with its own resolver and safety layer, of the loop's kinds, at the joint angles it will act from, which
is the ghost's own prediction, and keeps its joint motion for one tick, ``qd dt``. When a kept command acts
(``TickContext.command`` is that very command) one tick of it is dropped, and every older one (it acted, or the
link lost it); a substituted stop command (nothing has arrived yet, or it went stale) drops nothing. So

    q_ghost = q_measured + sum of the in-flight commands' qd dt

is the arm once the newest command has acted: ``horizon_s`` ahead, the newest command's timestamp plus the
measured input-to-valve latency (not the configured delay) plus its tick, less now. With ideal
actuators and a fixed delay it equals the arm's later pose (the kinematic case); hydraulic lag and the twist
aids are not predicted. Without a link nothing is in flight and the ghost is the arm.

Recorded: the ghost's primitives at ``/ghost/<link>`` (translucent, static shapes, a pose per recorded tick),
``/telemetry/aids/predict/{horizon_s, tool_pose, error_m}`` (the horizon, the ghost's tool pose, and the
distance [m] between a prediction and the tool when its time came, NaN until then); metrics ``predict``.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np

from app.control.resolvers import make_resolver
from app.core.command import OperatorCommand
from app.core.errors import CommandError
from app.robot.geometry import ArmGeometry, LinkShape, half_extents
from app.robot.robot_model import RobotModel, quaternion_xyzw
from app.session.context import SessionInfo, TickContext
from app.session.hooks import SessionHook
from app.session.twist import make_safety, resolve
from worlds.primitives import Shape

GHOST_RGBA = (0.35, 0.8, 1.0, 0.35)  # translucent cyan


def ghost_shape(shape: LinkShape) -> Shape:
    """A link primitive as the recorder's Shape, in the ghost colour (a sphere as its enclosing box)."""
    if shape.kind == "cylinder":
        return Shape("cylinder", shape.size, rgba=GHOST_RGBA)
    return Shape("box", half_extents(shape), rgba=GHOST_RGBA)


class PredictiveDisplay(SessionHook):
    """The ghost arm (module docstring). After each tick: ``q`` (n,) [rad], ``tool`` (the ghost's tool pose),
    ``placements`` (world placement per ``geometry.shapes`` entry) and ``horizon_s`` [s]."""

    def on_start(self, info: SessionInfo) -> None:
        cfg = self.cfg = info.cfg
        self.robot = RobotModel(cfg.urdf, cfg.tool_link, None if cfg.home is None else np.array(cfg.home))
        self.resolver = make_resolver(cfg.resolver)
        self.safety = make_safety(self.robot, cfg)
        self.geometry = ArmGeometry(self.robot)
        self.sink = info.sink
        self.paths = [f"/ghost/{s.link}_{i}" for i, s in enumerate(self.geometry.shapes)]
        for path, shape in zip(self.paths, self.geometry.shapes, strict=True):
            self.sink.static_shapes(path, [ghost_shape(shape)])
        self.flight: deque[tuple[OperatorCommand, np.ndarray]] = deque()  # (command, one tick's motion [rad] (n,))
        self.due: deque[tuple[float, np.ndarray]] = deque()  # (time [s], predicted tool position [m] (3,))
        self.errors: list[float] = []
        self.horizons: list[float] = []
        self.latency_s: float | None = None  # [s] input-to-valve latency of the last kept command that acted
        self._update(info.observation.q, 0.0, info.time_s, info.cfg.loop_dt_s)

    def _update(self, q: np.ndarray, finger_travel_m: float, time_s: float, dt_s: float) -> None:
        self.q = q
        self.tool = self.robot.fk(q)
        self.placements = self.geometry.placements(q, finger_travel_m)
        if not self.flight:
            self.horizon_s = 0.0
        elif self.latency_s is None:  # nothing has arrived yet: the delay is not known
            self.horizon_s = len(self.flight) * dt_s
        else:  # the newest in flight acts one measured latency after it was read, for one tick
            self.horizon_s = max(0.0, self.flight[-1][0].timestamp_s + self.latency_s + dt_s - time_s)
        if self.latency_s is not None or not self.flight:
            self.due.append((time_s + self.horizon_s, self.tool.position))

    def _motion(self, cmd: OperatorCommand, q: np.ndarray) -> np.ndarray:
        """The joint motion [rad] (n,) one tick of ``cmd`` makes from ``q`` (zero for a command that does not fit)."""
        pose, jac = self.robot.pose_and_jacobian(q)
        try:
            result, _, _ = resolve(cmd, q, pose.rotation, jac, self.robot, self.resolver, self.safety, self.cfg)
        except CommandError:
            return np.zeros(self.robot.n)
        return result.qd * self.cfg.loop_dt_s

    def after_tick(self, ctx: TickContext) -> None:
        flight = self.flight
        acting = next((i for i, (cmd, _) in enumerate(flight) if cmd is ctx.command), None)
        if acting is not None:  # it made one tick of its motion; older ones acted already or were lost
            for _ in range(acting + 1):
                flight.popleft()
            self.latency_s = ctx.latency_s
        q = np.clip(ctx.kinematics.q_measured + sum((m for _, m in flight), np.zeros(self.robot.n)),
                    self.robot.lower, self.robot.upper)
        newest = ctx.operator_command
        if newest is not None and newest is not ctx.command and newest.timestamp_s >= ctx.command.timestamp_s:
            motion = self._motion(newest, q)  # in flight: it will act from the ghost's pose
            flight.append((newest, motion))
            q = np.clip(q + motion, self.robot.lower, self.robot.upper)
        self._score(ctx)
        self._update(q, ctx.kinematics.finger_travel_m, ctx.time_s, ctx.dt_s)
        self.horizons.append(self.horizon_s)
        for path, placement in zip(self.paths, self.placements, strict=True):
            self.sink.body_pose(path, ctx.time_s, placement.translation, quaternion_xyzw(placement.rotation))
        pose = np.concatenate([self.tool.position, self.tool.quaternion_xyzw()])
        ctx.sink.scalars({"/telemetry/aids/predict/horizon_s": np.array([self.horizon_s]),
                          "/telemetry/aids/predict/tool_pose": pose,
                          "/telemetry/aids/predict/error_m": np.array([self._error])})

    def _score(self, ctx: TickContext) -> None:
        """Compare the predictions whose time has come with the tool now (``error_m``)."""
        self._error = float("nan")
        while self.due and self.due[0][0] <= ctx.time_s + 1e-9:
            _, predicted = self.due.popleft()
            self._error = float(np.linalg.norm(predicted - ctx.kinematics.pose.position))
            self.errors.append(self._error)

    def metrics(self) -> dict[str, Any]:
        err, horizon = np.asarray(self.errors), np.asarray(self.horizons)
        return {"predict": {"horizon_s_mean": float(horizon.mean()) if horizon.size else None,
                            "error_m_mean": float(err.mean()) if err.size else None,
                            "error_m_max": float(err.max()) if err.size else None}}

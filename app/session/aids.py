"""The loop's aid stage: the twist aids (``app/control/aids``) between the operator's twist and the resolver.

Per twist-mode tick with the dead-man held, the stage measures what the switched-on aids need, hands them an
:class:`~app.control.aids.AidContext` and returns the reshaped twist:

- guard points (keep-out): the corners of the gripper's boxes at the measured joint angles, the tool point, and
  the held object's spheres (a capsule's or cylinder's end centres with its radius, a box's corners);
- near points (proximity): ``Sim.closest_points`` from the arm and the held object to the world bodies the world
  watches (the floor and every body, except graspable ones and those its ``proximity().ignore`` names), within
  the slow-down distance, each with the map from the tool twist to that point's velocity.

It logs an ``aid`` event when the hardest-acting aid changes and when an aid engages or lets go, records
``/telemetry/aids/*`` from the first tick an aid is on, and counts per aid the ticks it acted and its engagements
(the metrics' ``aids``). Joint-space commands (the master arm) pass no twist aid.

With ``--aids smooth`` it also smooths the safety layer's output (:mod:`app.control.smoothing`), recording the
unsmoothed target as ``/telemetry/aids/smooth/target``.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np
import pinocchio as pin

from app.control.aids import AIDS, AidChain, AidContext, AidResult, NearPoint, make_chain
from app.control.safety import SafetyLayer, SafetyResult
from app.control.smoothing import JerkLimiter
from app.core.aids import WorldAids
from app.core.aids_config import AidsConfig
from app.robot.geometry import ArmGeometry
from app.robot.physics import Sim
from app.robot.robot_model import RobotModel
from app.session.context import KinematicState
from worlds.base import World, WorldBody
from worlds.primitives import Shape

EventSink = Callable[[str, str, str], None]  # (kind, text, level)
DAMPING = 0.01  # damping of the tool Jacobian's pseudo-inverse in the near points' velocity maps


def guard_spheres(shapes: tuple[Shape, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Sphere centres (k, 3) [m] in the body frame and radii (k,) [m] that cover a held body's shapes."""
    centres, radii = [], []
    for s in shapes:
        rot, pos = s.rotation(), np.asarray(s.position)
        if s.kind == "box":
            corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * np.asarray(s.size)
            centres += list(pos + corners @ rot.T)
            radii += [0.0] * 8
        else:
            r, length = s.size
            for end in (-0.5, 0.0, 0.5):
                centres.append(pos + rot @ np.array([0.0, 0.0, end * length]))
                radii.append(r)
    return np.array(centres).reshape(-1, 3), np.array(radii)


class AidStage:
    """Runs the twist aids for the loop (module docstring).

    Args:
        config: the aid settings; world: the task world (its declarations); sim, robot: the arm.
        bodies: the world's bodies; event: the session's event log; max_linear_mps, max_angular_radps, dt_s:
            the session's full-scale speeds and control tick.
    """

    def __init__(self, config: AidsConfig, world: World, sim: Sim, robot: RobotModel, bodies: list[WorldBody],
                 event: EventSink, max_linear_mps: float, max_angular_radps: float, dt_s: float) -> None:
        self.declared = WorldAids(tuple(world.keep_out()), world.guide(), world.proximity())
        self.chain: AidChain = make_chain(self.declared, [n for n in config.names if n in AIDS])
        self.sim, self.robot, self.event = sim, robot, event
        self.speeds, self.dt_s = (max_linear_mps, max_angular_radps), dt_s
        self.geometry = ArmGeometry(robot)
        self.hand_links = {s.link for s in self.geometry.shapes if s.hand}
        self.link_names = {i: name for name, i in sim.link_index.items()}
        ignore = set(self.declared.proximity.ignore)
        self.names = {b.body_id: b.name for b in bodies}
        watched = [b for b in bodies if not b.graspable and b.name not in ignore and b.name.split("/")[0] not in ignore]
        floor = set() if "floor" in ignore else {sim.floor_id}  # "floor" may be ignored by name too
        self.watched = sorted({b.body_id for b in watched} | floor)
        self.names[sim.floor_id] = "floor"
        self.others = [n for n in config.names if n not in AIDS]  # predict (a hook) and smooth
        self.smoother = JerkLimiter(robot.velocity_limit, dt_s, config.smooth_accel_radps2,
                                    config.smooth_jerk_radps3) if config.on("smooth") else None
        self.last = AidResult(np.zeros(6))
        self.operator_twist = np.zeros(6)
        self.smooth_target = np.zeros(robot.n)
        self.recording = bool(self.chain.enabled) or self.smoother is not None
        self._active = ""
        self._engaged: set[str] = set()
        self.acted_ticks: Counter[str] = Counter()
        self.any_acted_ticks = 0
        self.engagements: Counter[str] = Counter()

    # -- the stage ------------------------------------------------------------------------------------------
    def shape(self, twist: np.ndarray, kin: KinematicState, held: WorldBody | None) -> np.ndarray:
        """The twist (6,) the resolver gets for the operator's world ``twist`` (6,) [m/s, rad/s] at ``kin``."""
        self.operator_twist = twist
        if not self.chain.enabled:
            self.last = AidResult(twist)
            return twist
        self.recording = True
        self.last = self.chain.apply(twist, self.context(kin, held))
        return self.last.twist

    def idle(self) -> None:
        """Start a tick: nothing has acted yet (it stays so without a twist to shape: dead-man released, a
        joint-space command)."""
        self.operator_twist = np.zeros(6)
        self.last = AidResult(np.zeros(6), severities={n: 0.0 for n in self.chain.enabled})

    def finish(self, result: SafetyResult, enable: bool, q: np.ndarray, safety: SafetyLayer) -> SafetyResult:
        """End the tick's aid work: count and log what acted (an event when the hardest-acting aid changes or
        an aid engages or lets go), and return ``result`` with jerk-limited joint velocities (``--aids smooth``)
        within ``safety``'s position bounds at ``q`` [rad] (n,); unchanged without smoothing."""
        acted = self.last
        if acted.acted:
            for name in acted.acted:
                self.acted_ticks[name] += 1
            self.any_acted_ticks += 1
        if acted.aid != self._active:
            if acted.aid:
                self.event("aid", f"{acted.aid} acts (severity {acted.severity:.2f})", "info")
            self._active = acted.aid
        self._note_engagement()
        if self.smoother is None:
            return result
        self.smooth_target = result.qd
        low, high = safety.bounds(q, self.dt_s)
        return replace(result, qd=self.smoother.apply(result.qd, low, high, enable))

    def _note_engagement(self) -> None:
        if not self.chain.enabled and not self._engaged:  # every aid off (the usual session): nothing to note
            return
        engaged = {a.name for a in self.chain.aids if a.name in self.chain.enabled and a.engaged}
        for name in sorted(engaged - self._engaged):
            self.engagements[name] += 1
            self.event("aid", f"{name} engaged", "info")
        for name in sorted(self._engaged - engaged):
            self.event("aid", f"{name} let go", "info")
        self._engaged = engaged

    def reset(self) -> None:
        """Forget the aids' and the smoother's state (a teleport)."""
        self.chain.reset()
        if self.smoother is not None:
            self.smoother.reset()

    def toggle(self, name: str) -> None:
        """Switch twist aid ``name`` on or off (the console's key), logged as an event."""
        on = self.chain.toggle(name)
        self.recording = self.recording or on
        self.event("aid", f"{name} switched {'on' if on else 'off'}", "info")

    # -- measurements -----------------------------------------------------------------------------------
    def context(self, kin: KinematicState, held: WorldBody | None) -> AidContext:
        """This tick's :class:`AidContext` (only what the switched-on aids use is measured)."""
        enabled = self.chain.enabled
        points, radii = np.zeros((0, 3)), np.zeros(0)
        if "keepout" in enabled:
            points, radii = self._guard(kin, held)
        near = self._near(kin, held) if "proximity" in enabled else ()
        return AidContext(self.dt_s, kin.pose.position, kin.pose.rotation, *self.speeds, points, radii, near,
                          held is not None)

    def _guard(self, kin: KinematicState, held: WorldBody | None) -> tuple[np.ndarray, np.ndarray]:
        corners = self.geometry.hand_corners(kin.q_true, kin.finger_travel_m)
        points, radii = [kin.pose.position[None, :], corners], [np.zeros(1), np.zeros(len(corners))]
        if held is not None:
            local, r = guard_spheres(held.shapes)
            position, rotation = self.sim.body_pose(held.body_id, held.link_index)
            points.append(position + local @ rotation.T)
            radii.append(r)
        return np.vstack(points), np.concatenate(radii)

    def _near(self, kin: KinematicState, held: WorldBody | None) -> tuple[NearPoint, ...]:
        reach = self.declared.proximity.slow_down_m
        found = self.sim.closest_points(self.sim.arm_id, self.watched, reach)
        if held is not None:
            found += self.sim.closest_points(held.body_id, [b for b in self.watched if b != held.body_id], reach)
        jac = kin.jacobian
        pinv = jac.T @ np.linalg.inv(jac @ jac.T + DAMPING**2 * np.eye(6))  # (n, 6)
        out = []
        for cp in sorted(found, key=lambda c: c.distance_m):
            r = cp.position_a - kin.pose.position
            link = self.link_names.get(cp.link_a, "")
            if cp.body_a != self.sim.arm_id or link in self.hand_links or not link:
                velocity_map = np.hstack([np.eye(3), -pin.skew(r)])  # rigid with the tool
            else:
                velocity_map = self.robot.point_jacobian(kin.q_measured, link, cp.position_a) @ pinv
            out.append(NearPoint(self.names.get(cp.body_b, f"body {cp.body_b}"), cp.distance_m, cp.normal,
                                 velocity_map))
        return tuple(out)

    # -- telemetry --------------------------------------------------------------------------------------
    def scalars(self) -> dict[str, np.ndarray]:
        """``/telemetry/aids/*`` for this tick (empty until an aid was first switched on)."""
        if not self.recording:
            return {}
        names = self.chain.names
        out = {"/telemetry/aids/severity": np.array([self.last.severities.get(n, 0.0) for n in names]),
               "/telemetry/aids/enabled": np.array([float(n in self.chain.enabled) for n in names]),
               "/telemetry/aids/engaged": np.array([float(n in self._engaged) for n in names]),
               "/telemetry/aids/operator_twist": np.asarray(self.operator_twist, dtype=float)}
        if self.smoother is not None:
            out["/telemetry/aids/smooth/target"] = np.asarray(self.smooth_target, dtype=float)
        return out

    def metrics(self) -> dict[str, Any]:
        """The metrics' ``aids`` entry: aids on at the end, ticks each twist aid acted and ticks any did,
        engagements."""
        return {"aids": {"enabled": [n for n in self.chain.names if n in self.chain.enabled] + self.others,
                         "acted_ticks": dict(self.acted_ticks), "any_acted_ticks": self.any_acted_ticks,
                         "engagements": dict(self.engagements)}}

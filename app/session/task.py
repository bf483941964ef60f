"""Task scoring for every world: a session hook that runs the gripper, polls the world's status, counts contacts
and records world bodies. Its metrics are merged into ``--metrics-out`` (README "Task metrics").

Per control tick (after the physics steps and sensing) it reads the arm's contact points once and
1. updates the :class:`~app.session.grasp.GraspManager` with the tick's gripper request (grasp/release/drop events);
2. asks the world for its :class:`~worlds.base.TaskStatus` (success, progress, per-world details);
3. counts collisions: a contact between an arm link and a world body (or the floor) that begins this tick,
   except with the held object and the fingers touching a graspable object (that is manipulation); each is an
   event;
4. keeps the peak contact force: the largest summed normal force of one contact pair between the arm, or the
   object it holds, and the environment (non-graspable world bodies and the floor);
5. records the world's moving bodies' poses (``/world/<body>``), the task status (``/telemetry/task/*``), the
   phase changes (``/task/phase``) and, once, a description of the world and its bodies (``/task/world``).
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

import numpy as np
import pybullet

from app.session.grasp import TOUCH_M, GraspConfig, GraspManager
from app.session.hooks import SessionHook, TickRecord
from worlds import WORLD_MODULES, get_world_plugin
from worlds.base import TaskStatus, World, WorldBody

if TYPE_CHECKING:
    from app.session.loop import Session


class TaskMetrics:
    """Accumulators of one session's task metrics (SI units; None for what never happened)."""

    def __init__(self) -> None:
        self.completion_time_s: float | None = None
        self.time_to_grasp_s: float | None = None
        self.tool_path_m = 0.0
        self.collisions = 0
        self.peak_contact_force_n = 0.0
        self.grasps = self.releases = self.drops = 0
        self.details_at_success: dict[str, float] | None = None
        self._last_tool: np.ndarray | None = None

    def add_tool(self, position: np.ndarray) -> None:
        """Tool position [m] (3,) after a tick: adds to the path length."""
        if self._last_tool is not None:
            self.tool_path_m += float(np.linalg.norm(position - self._last_tool))
        self._last_tool = position.copy()

    def summary(self, status: TaskStatus) -> dict[str, Any]:
        details = {k: float(v) for k, v in status.details.items()}
        return {"success": self.completion_time_s is not None, "completion_time_s": self.completion_time_s,
                "time_to_grasp_s": self.time_to_grasp_s, "tool_path_m": self.tool_path_m,
                "collisions": self.collisions, "peak_contact_force_N": self.peak_contact_force_n,
                "grasps": self.grasps, "releases": self.releases, "drops": self.drops,
                "task": {"phase": status.phase, "progress": float(status.progress), "details": details,
                         "details_at_success": self.details_at_success}}


class TaskMonitor(SessionHook):
    """The loop's task hook (module docstring). ``success`` turns True the first tick the world reports it."""

    def __init__(self, world: World, grasp: GraspConfig | None = None) -> None:
        self.world = world
        self.grasp_config = grasp or GraspConfig()
        self.totals = TaskMetrics()
        self.status = TaskStatus()
        self.success = False

    @classmethod
    def from_args(cls, world: World, args: argparse.Namespace | None) -> TaskMonitor:
        return cls(world, GraspConfig.from_args(args))

    def on_start(self, session: Session) -> None:
        sim = self.sim = session.sim
        self.bodies: list[WorldBody] = self.world.bodies()
        self.grasp = GraspManager(sim, self.bodies, self.grasp_config)
        self.names = {(b.body_id, b.link_index): b for b in self.bodies}
        self.body_names = {b.body_id: b.name.split("/")[0] for b in self.bodies}  # fallback: the body's group
        self.link_names = {i: name for name, i in sim.link_index.items()}
        self.fingers = set(self.grasp.fingers)
        self.graspable = {key for key, b in self.names.items() if b.graspable}
        self._touching: set[tuple[int, int, int]] = set()
        self._moving = [b for b in self.bodies if not b.static]
        self.status = self.world.status(sim)
        self._phase: str | None = None  # the phase last recorded
        self._logged_shapes = False  # logged at the first tick, after the review hook set the recording up
        js = sim.joint_state()  # the scene at the start, recorded with the shapes (the first tick is later)
        self._start = (session.time_s, js.q.copy(), js.finger_travel_m, [(b, *self._pose(b)) for b in self._moving])

    def _pose(self, b: WorldBody) -> tuple[tuple, tuple]:
        c = self.sim.client
        if b.link_index < 0:
            return c.getBasePositionAndOrientation(b.body_id)
        s = c.getLinkState(b.body_id, b.link_index, computeForwardKinematics=1)
        return s[0], s[1]

    def _name(self, body: int, link: int) -> str:
        b = self.names.get((body, link))
        if b is not None:
            return b.name
        return "floor" if body == self.sim.floor_id else self.body_names.get(body, f"body {body}")

    def after_tick(self, session: Session, tick: TickRecord) -> None:
        sim, m = self.sim, self.totals
        points = sim.arm_contact_points()
        for e in self.grasp.update(tick.command.gripper, points):
            session.event(e.kind, e.text)
            if e.kind == "grasp":
                m.grasps += 1
                m.time_to_grasp_s = tick.time_s if m.time_to_grasp_s is None else m.time_to_grasp_s
            elif e.kind == "release":
                m.releases += 1
            else:
                m.drops += 1
        held = self.grasp.held
        session.ignore_contacts.clear()
        if held is not None:
            session.ignore_contacts.add(held.body_id)
        self._collisions(session, points, held)
        m.add_tool(tick.observation.tool_position)
        self.status = self.world.status(sim)
        if self.status.success and not self.success:
            self.success = True
            m.completion_time_s = tick.time_s
            m.details_at_success = {k: float(v) for k, v in self.status.details.items()}
            session.event("task", f"{self.world.name} succeeded at {tick.time_s:.2f} s")
        if session.recorder is not None:
            if not self._logged_shapes:
                self._log_shapes(session)
            if self.status.phase != self._phase:
                self._phase = self.status.phase
                session.recorder.text("/task/phase", tick.time_s, f"{tick.time_s:7.2f} s  {self.status.phase or '-'} "
                                      f"(progress {100 * self.status.progress:.0f}%)")
            for b in self._moving:
                p, q = self._pose(b)
                session.recorder.body_pose(f"/world/{b.name}", tick.time_s, p, q)

    def _log_shapes(self, session: Session) -> None:
        rec = session.recorder
        start_s, q, fingers, poses = self._start
        rec.arm_pose(start_s, np.concatenate([q, np.full(rec.n_fingers, fingers)]))
        for b, p, quat in poses:
            rec.body_pose(f"/world/{b.name}", start_s, p, quat)
        for b in self.bodies:
            session.recorder.static_shapes(f"/world/{b.name}", b.shapes)
            if b.static:
                p, q = self._pose(b)
                session.recorder.body_pose(f"/world/{b.name}", None, p, q)
        session.recorder.static_text("/task/world", self.describe())
        self._logged_shapes = True

    def describe(self) -> str:
        """Markdown: the world, what its task asks, its bodies and the task details recorded."""
        summary = get_world_plugin(self.world.name).summary if self.world.name in WORLD_MODULES else ""
        lines = [f"**{self.world.name}**: {summary}", "", "| body | kind | shapes |", "|---|---|---|"]
        for b in self.bodies:
            kind = "static" if b.static else "graspable" if b.graspable else "moving"
            lines.append(f"| {b.name} | {kind} | {len(b.shapes)} |")
        if self.status.details:
            lines += ["", "details: " + ", ".join(self.status.details)]
        return "\n".join(lines)

    def _collisions(self, session: Session, points: list[tuple], held: WorldBody | None) -> None:
        forces: dict[tuple[int, int, int], float] = {}
        held_key = None if held is None else (held.body_id, held.link_index)
        for p in points:
            arm_link, body, link = p[3], p[2], p[4]
            if body == self.sim.arm_id or (body, link) == held_key or p[8] > TOUCH_M:
                continue
            if arm_link in self.fingers and (body, link) in self.graspable:
                continue
            key = (arm_link, body, link)
            forces[key] = forces.get(key, 0.0) + p[9]
        for key in forces.keys() - self._touching:
            self.totals.collisions += 1
            session.event("collision", f"{self.link_names.get(key[0], key[0])} touched {self._name(key[1], key[2])}",
                          "warn")
        self._touching = set(forces)
        if held is not None:  # what the held object presses on: the environment, not the chain it hangs from
            for p in pybullet.getContactPoints(bodyA=held.body_id, linkIndexA=held.link_index,
                                               physicsClientId=self.sim.client._client):
                if p[2] != self.sim.arm_id and (p[2], p[4]) not in self.graspable and p[8] <= TOUCH_M:
                    key = (-2, p[2], p[4])
                    forces[key] = forces.get(key, 0.0) + p[9]
        if forces:
            self.totals.peak_contact_force_n = max(self.totals.peak_contact_force_n, max(forces.values()))

    def scalars(self) -> dict[str, np.ndarray]:
        out = {"/telemetry/task/progress": np.array([self.status.progress]),
               "/telemetry/task/success": np.array([float(self.status.success)]),
               "/telemetry/task/held": np.array([float(self.grasp.held is not None)])}
        for key, value in self.status.details.items():
            out[f"/telemetry/task/{key}"] = np.array([float(value)])
        return out

    def on_close(self, session: Session) -> None:
        if hasattr(self, "grasp"):
            self.grasp.reset()  # takes any payload off the arm's dynamic model

    def metrics(self) -> dict[str, object]:
        return self.totals.summary(self.status)

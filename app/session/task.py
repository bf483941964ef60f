"""Task scoring for every world: a loop stage that runs the gripper, polls the world's status, counts contacts
and records world bodies. Its metrics are merged into ``--metrics-out`` (README "Task metrics").

Per control tick (after the physics steps, inside sensing) it reads the arm's contact points once and
1. updates the :class:`~app.session.grasp.GraspManager` with the tick's gripper request (grasp/release/drop events);
2. asks the world for its :class:`~worlds.base.TaskStatus` (success, progress, per-world details);
3. counts collisions: a contact between an arm link and a world body (or the floor) that begins this tick,
   except with the held object and the fingers touching a graspable object (that is manipulation); each is an
   event;
4. keeps the peak contact force: the largest summed normal force of one contact pair between the arm, or the
   object it holds, and the environment (non-graspable world bodies and the floor);
5. records the world's moving bodies' poses (``/world/<body>``), the task status (``/telemetry/task/*``), the
   phase changes (``/task/phase``) and, once, a description of the world and its bodies (``/task/world``).

It returns a :class:`TaskTick` in the same tick: the status and the bodies whose contact with the arm is not
"contact" (the held object), which the sensing stage uses for ``Observation.in_contact``; the loop ends a
headless run itself once ``success`` turns True.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pybullet

from app.core.command import Gripper
from app.robot.physics import Sim
from app.session.grasp import TOUCH_M, GraspConfig, GraspManager
from app.session.telemetry import NullSink, TelemetrySink
from worlds import WORLD_MODULES, get_world_plugin
from worlds.base import TaskStatus, World, WorldBody

EventSink = Callable[[str, str, str], None]  # (kind, text, level)
NOTHING: frozenset[int] = frozenset()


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
            step = position - self._last_tool  # np.linalg.norm's arithmetic (dot, then sqrt) without its wrapper
            self.tool_path_m += math.sqrt(step.dot(step))
        self._last_tool = position.copy()

    def summary(self, status: TaskStatus) -> dict[str, Any]:
        details = {k: float(v) for k, v in status.details.items()}
        return {"success": self.completion_time_s is not None, "completion_time_s": self.completion_time_s,
                "time_to_grasp_s": self.time_to_grasp_s, "tool_path_m": self.tool_path_m,
                "collisions": self.collisions, "peak_contact_force_N": self.peak_contact_force_n,
                "grasps": self.grasps, "releases": self.releases, "drops": self.drops,
                "task": {"phase": status.phase, "progress": float(status.progress), "details": details,
                         "details_at_success": self.details_at_success}}


@dataclass(frozen=True)
class TaskTick:
    """The task stage's result for one tick: the world's status, whether it has succeeded (latched: True from
    the first tick the world reports success), the held object (None) and the body ids whose contact with the
    arm does not count as contact."""

    status: TaskStatus
    success: bool
    held: WorldBody | None
    ignore: frozenset[int]


class TaskMonitor:
    """The loop's task stage (module docstring). ``success`` turns True the first tick the world reports it."""

    def __init__(self, world: World, grasp: GraspConfig | None = None) -> None:
        self.world = world
        self.grasp_config = grasp or GraspConfig()
        self.totals = TaskMetrics()
        self.status = TaskStatus()
        self.success = False
        self.grasp: GraspManager | None = None

    def start(self, sim: Sim, sink: TelemetrySink, event: EventSink) -> TaskTick:
        """Bind to the built world (after ``reset``); returns the status before the first tick."""
        self.sim, self.sink, self.event = sim, sink, event
        self.bodies: list[WorldBody] = self.world.bodies()
        self.grasp = GraspManager(sim, self.bodies, self.grasp_config)
        if not self.grasp.enabled and any(b.graspable for b in self.bodies):
            event("grasp_off", self.grasp.reason, "warn")
        self.names = {(b.body_id, b.link_index): b for b in self.bodies}
        self.body_names = {b.body_id: b.name.split("/")[0] for b in self.bodies}  # fallback: the body's group
        self.link_names = {i: name for name, i in sim.link_index.items()}
        self.fingers = set(self.grasp.fingers)
        self.graspable = {key for key, b in self.names.items() if b.graspable}
        self._touching: set[tuple[int, int, int]] = set()
        self._moving = [b for b in self.bodies if not b.static]
        self._moving_paths = [f"/world/{b.name}" for b in self._moving]
        self._links_of: dict[int, tuple[list[int], list[int]]] = {}  # body id -> (indices in _moving, link indices)
        for i, b in enumerate(self._moving):
            if b.link_index >= 0:
                rows, links = self._links_of.setdefault(b.body_id, ([], []))
                rows.append(i)
                links.append(b.link_index)
        self._bases = [(i, b.body_id) for i, b in enumerate(self._moving) if b.link_index < 0]
        self._records = type(sink) is not NullSink  # without a recording nobody reads the per-tick poses and scalars
        self.status = self.world.status(sim)
        self._phase: str | None = None  # the phase last recorded
        js = sim.joint_state()  # the scene at the start, recorded with the shapes (the first tick is later)
        self._start = (js.q.copy(), js.finger_travel_m, [(b, *self._pose(b)) for b in self._moving])
        return TaskTick(self.status, self.success, None, frozenset())

    def log_shapes(self, time_s: float) -> None:
        """Log, once and after the hooks set the recording up: the arm and the moving bodies where they start,
        every body's shapes, the static bodies' poses and a description of the world (``/task/world``)."""
        q, fingers, poses = self._start
        self.sink.arm_pose(time_s, q, fingers)
        for b, p, quat in poses:
            self.sink.body_pose(f"/world/{b.name}", time_s, p, quat)
        for b in self.bodies:
            self.sink.static_shapes(f"/world/{b.name}", b.shapes)
            if b.static:
                p, quat = self._pose(b)
                self.sink.body_pose(f"/world/{b.name}", None, p, quat)
        self.sink.static_text("/task/world", self.describe())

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

    def _pose(self, b: WorldBody) -> tuple[tuple, tuple]:
        c = self.sim.client
        if b.link_index < 0:
            return c.getBasePositionAndOrientation(b.body_id)
        s = c.getLinkState(b.body_id, b.link_index, computeForwardKinematics=1)
        return s[0], s[1]

    def moving_poses(self) -> list[tuple[tuple, tuple]]:
        """(position [m], xyzw quaternion) of every moving body now, in ``bodies()`` order: one batched
        ``getLinkStates`` per multibody (the same forward kinematics as one ``getLinkState`` per link)."""
        cid = self.sim.client._client
        out: list[tuple[tuple, tuple]] = [((), ())] * len(self._moving)
        for i, body in self._bases:
            out[i] = pybullet.getBasePositionAndOrientation(body, physicsClientId=cid)
        for body, (rows, links) in self._links_of.items():
            states = pybullet.getLinkStates(body, links, computeForwardKinematics=1, physicsClientId=cid)
            for i, state in zip(rows, states, strict=True):
                out[i] = (state[0], state[1])
        return out

    def _name(self, body: int, link: int) -> str:
        b = self.names.get((body, link))
        if b is not None:
            return b.name
        return "floor" if body == self.sim.floor_id else self.body_names.get(body, f"body {body}")

    def update(self, time_s: float, gripper: Gripper, tool_position: np.ndarray) -> TaskTick:
        """One tick after the physics steps: the gripper request acted on, the tool position [m] (3,)."""
        sim, m = self.sim, self.totals
        points = sim.arm_contact_points()
        for e in self.grasp.update(gripper, points):
            self.event(e.kind, e.text, "info")
            if e.kind == "grasp":
                m.grasps += 1
                m.time_to_grasp_s = time_s if m.time_to_grasp_s is None else m.time_to_grasp_s
            elif e.kind == "release":
                m.releases += 1
            else:
                m.drops += 1
        held = self.grasp.held
        self._collisions(points, held)
        m.add_tool(tool_position)
        self.status = self.world.status(sim)
        if self.status.success and not self.success:
            self.success = True
            m.completion_time_s = time_s
            m.details_at_success = {k: float(v) for k, v in self.status.details.items()}
            self.event("task", f"{self.world.name} succeeded at {time_s:.2f} s", "info")
        if self.status.phase != self._phase:
            self._phase = self.status.phase
            self.sink.text("/task/phase", time_s, f"{time_s:7.2f} s  {self.status.phase or '-'} "
                           f"(progress {100 * self.status.progress:.0f}%)")
        if self._records:
            for path, (p, q) in zip(self._moving_paths, self.moving_poses(), strict=True):
                self.sink.body_pose(path, time_s, p, q)
            self.sink.scalars(self.scalars())
        return TaskTick(self.status, self.success, held, NOTHING if held is None else frozenset({held.body_id}))

    def _collisions(self, points: list[tuple], held: WorldBody | None) -> None:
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
            self.event("collision", f"{self.link_names.get(key[0], key[0])} touched {self._name(key[1], key[2])}",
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
        """The task status as per-tick telemetry (``/telemetry/task/*``)."""
        out = {"/telemetry/task/progress": np.array([self.status.progress]),
               "/telemetry/task/success": np.array([float(self.status.success)]),
               "/telemetry/task/held": np.array([float(self.grasp is not None and self.grasp.held is not None)])}
        for key, value in self.status.details.items():
            out[f"/telemetry/task/{key}"] = np.array([float(value)])
        return out

    def close(self) -> None:
        """Take any payload off the arm's dynamic model (the session closes)."""
        if self.grasp is not None:
            self.grasp.reset()

    def metrics(self) -> dict[str, object]:
        return self.totals.summary(self.status)

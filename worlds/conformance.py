"""Conformance checks for the World contract (worlds/base.py), as a library function (like Gymnasium's
``check_env``; "reset twice" is its ``check_reset_seed_determinism``). Run it on your own world, in your CI::

    from worlds.conformance import check_world
    check_world(MyWorld())          # or a WorldPlugin, or a registered name ("pin_place")

It builds the world in a fresh physics client with the project's arm (or ``urdf``/``tool_link``) and raises
:class:`~app.core.errors.ConformanceError` (an ``AssertionError`` too) saying which rule broke and what to fix:

1. every body of ``bodies()`` exists in the client, with primitive shapes of known kinds and a unique name;
2. ``reset(seed)`` twice gives the same state (poses, velocities, joints of every world body) after the world
   was stepped in between;
3. 1 s with the arm's motors off (it falls on the world) keeps every state finite, and ``status(sim)`` is a
   TaskStatus with progress in [0, 1], a bool success, a phase name and finite details;
4. ``plan(tool_home)`` is a non-empty list of Waypoints with finite (3,) positions and orthonormal rotations;
5. ``camera_target()`` is None or a finite point (3,) [m];
6. the aid declarations are of their types (:mod:`app.core.aids`): ``keep_out()`` a tuple of zones, ``guide()``
   None or a GuideAxis, ``proximity()`` ProximityDistances whose ``ignore`` names bodies the world has (or "floor").
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from app.core.aids import GuideAxis, KeepOutBox, KeepOutPlane, ProximityDistances
from app.core.config import DEFAULT_URDF
from app.core.errors import ConformanceError
from app.core.observation import Waypoint
from app.robot.physics import Sim
from app.robot.robot_model import RobotModel
from worlds import get_world_plugin
from worlds.base import TaskStatus, World, WorldPlugin

SHAPE_KINDS = ("box", "cylinder", "capsule")


def world_state(sim: Sim, world: World) -> np.ndarray:
    """Every world body's pose and velocity, and every joint of a multi-link world body, flattened."""
    c = sim.client
    out: list[float] = []
    for body in sorted({b.body_id for b in world.bodies()}):
        p, q = c.getBasePositionAndOrientation(body)
        v, w = c.getBaseVelocity(body)
        out += [*p, *q, *v, *w]
        out += [x for j in range(c.getNumJoints(body)) for x in c.getJointState(body, j)[:2]]
    return np.array(out)


def _fail(world: World, rule: str) -> None:
    raise ConformanceError(f"world {world.name or type(world).__name__}: {rule}")


def _check_bodies(sim: Sim, world: World) -> None:
    names = [b.name for b in world.bodies()]
    if len(set(names)) != len(names):
        _fail(world, f"bodies() names must be unique (they are entity paths), got {names}")
    for b in world.bodies():
        if not sim.client.getBodyInfo(b.body_id):
            _fail(world, f"body {b.name!r} (id {b.body_id}) is not in the physics client; create it in build(sim)")
        bad = [s.kind for s in b.shapes if s.kind not in SHAPE_KINDS]
        if bad:
            _fail(world, f"body {b.name!r} has shapes of kind {bad}; use one of {', '.join(SHAPE_KINDS)}")


def _steps(sim: Sim, world: World, n: int, status_every: int = 0) -> None:
    for k in range(n):
        world.before_step(sim)
        sim.step()
        if status_every and k % status_every == 0:
            _check_status(world, world.status(sim))


def _check_status(world: World, status: object) -> None:
    if not isinstance(status, TaskStatus) or not isinstance(status.success, bool):
        _fail(world, f"status(sim) must return a TaskStatus with a bool success, got {status!r}")
    if not 0.0 <= status.progress <= 1.0 or not status.phase:
        _fail(world, f"status progress must lie in [0, 1] with a phase name, got {status.progress!r}, "
                     f"{status.phase!r}")
    if not all(np.isfinite(float(v)) for v in status.details.values()):
        _fail(world, f"status details must be finite numbers, got {status.details}")


def _check_plan(world: World, plan: object) -> None:
    if not isinstance(plan, list) or not plan or not all(isinstance(wp, Waypoint) for wp in plan):
        _fail(world, f"plan(tool_home) must return a non-empty list of Waypoints, got {plan!r}")
    for wp in plan:
        if np.shape(wp.position) != (3,) or not np.all(np.isfinite(wp.position)):
            _fail(world, f"waypoint {wp.label!r}: position must be a finite (3,) point [m], got {wp.position!r}")
        if wp.rotation is not None and not np.allclose(wp.rotation @ wp.rotation.T, np.eye(3), atol=1e-9):
            _fail(world, f"waypoint {wp.label!r}: rotation must be orthonormal (3, 3)")


def _check_aids(world: World) -> None:
    zones = world.keep_out()
    if not isinstance(zones, tuple) or not all(isinstance(z, KeepOutPlane | KeepOutBox) for z in zones):
        _fail(world, f"keep_out() must return a tuple of KeepOutPlane / KeepOutBox, got {zones!r}")
    guide = world.guide()
    if guide is not None and not isinstance(guide, GuideAxis):
        _fail(world, f"guide() must return None or a GuideAxis, got {guide!r}")
    distances = world.proximity()
    if not isinstance(distances, ProximityDistances):
        _fail(world, f"proximity() must return ProximityDistances, got {distances!r}")
    known = {"floor"} | {b.name for b in world.bodies()} | {b.name.split("/")[0] for b in world.bodies()}
    unknown = sorted(set(distances.ignore) - known)
    if unknown:
        _fail(world, f"proximity().ignore names {unknown}, which are no bodies of the world; use names from: "
                     f"{', '.join(sorted(known))}")


def check_world(target: World | WorldPlugin | str, urdf: Path = DEFAULT_URDF, tool_link: str = "tool",
                seed: int = 5) -> None:
    """Run every check on ``target`` (module docstring) in a fresh physics client, closed afterwards."""
    if isinstance(target, str):
        target = get_world_plugin(target)
    world = target.make(None) if isinstance(target, WorldPlugin) else target
    if not isinstance(world, World):
        raise ConformanceError(f"check_world needs a World, a WorldPlugin or a registered name, got "
                                    f"{type(world).__name__}")
    robot = RobotModel(urdf, tool_link)
    sim = Sim(robot)
    try:
        world.build(sim)
        _check_bodies(sim, world)
        world.reset(seed)
        sim.reset_arm(robot.home)
        first = world_state(sim, world)
        _steps(sim, world, 300)
        world.reset(seed)
        sim.reset_arm(robot.home)
        again = world_state(sim, world)
        if first.shape != again.shape or not np.allclose(again, first, atol=1e-9):
            _fail(world, f"reset({seed}) twice gave different states; reset every body (pose, velocity, joints) "
                         "and every random draw from the seed")
        _steps(sim, world, 1000, status_every=10)  # 1 s, the arm's motors off: it falls on the world
        if not np.all(np.isfinite(world_state(sim, world))):
            _fail(world, "a body's state went non-finite within 1 s; check masses, contacts and sub-steps")
        _check_plan(world, world.plan(robot.fk(robot.home)))
        target_point = world.camera_target()
        if target_point is not None and (np.shape(target_point) != (3,) or not np.all(np.isfinite(target_point))):
            _fail(world, f"camera_target() must be None or a finite point (3,) [m], got {target_point!r}")
        _check_aids(world)
    finally:
        sim.close()

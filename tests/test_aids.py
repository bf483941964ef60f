"""Twist aids on the command path: the guidance fixture, keep-out zones and the proximity slow-down, in sessions
with ideal actuators (the aids are kinematic), plus their contracts and registry."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from app.control.aids import AIDS, AidContext, KeepOutZones, make_chain
from app.core.aids import GuideAxis, KeepOutBox, KeepOutPlane, ProximityDistances, WorldAids
from app.core.aids_config import AidsConfig, parse_aids
from app.core.command import OperatorCommand
from app.core.config import SessionConfig
from app.core.errors import ConfigError, UnknownNameError
from app.core.observation import Observation
from app.robot.geometry import ArmGeometry
from app.robot.physics import Sim
from app.robot.robot_model import RobotModel, rotation_error
from app.session.aids import guard_spheres
from app.session.loop import Session
from drivers.base import Driver, Health, HealthState
from tests.conftest import ConstantDriver
from worlds.base import WorldBody
from worlds.empty import EmptyWorld
from worlds.pin_place.world import PinPlaceWorld
from worlds.primitives import Shape, create_body


def reach(robot: RobotModel, position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """Joint angles [rad] that put the tool at ``position`` [m] with ``rotation`` (Gauss-Newton from home)."""
    q = robot.home.copy()
    for _ in range(100):
        pose, jac = robot.pose_and_jacobian(q)
        err = np.concatenate([position - pose.position, rotation_error(rotation, pose.rotation)])
        if np.linalg.norm(err) < 1e-10:
            return q
        q = np.clip(q + np.linalg.lstsq(jac, err, rcond=None)[0], robot.lower + 0.02, robot.upper - 0.02)
    raise AssertionError(f"cannot reach {position}")


def _cfg(aids: str, world: str = "empty") -> SessionConfig:
    return SessionConfig(world=world, actuators="ideal", duration_s=None, aids=AidsConfig(aids=aids))


# -- guidance fixture ---------------------------------------------------------------------------------------
def _sideways_push(aids: str, offset_m: float, seconds: float) -> tuple[np.ndarray, np.ndarray]:
    """Distance [m] of the tool point from pin_place's hole axis and the angle [rad] between the tool's axis along
    the holes and the axis, per tick, while the operator pushes forward, sideways, down and twists."""
    driver = ConstantDriver(enable=True, twist=(0.6, 0.5, -0.4, 0.5, -0.4, 0.3))
    with Session(_cfg(aids, "pin_place"), driver=driver) as session:
        axis = session.world.guide()
        home = session.home_pose
        start = np.asarray(axis.point) + np.array([offset_m, -0.60, 0.0])  # the pin's tip 0.13 m before the plate
        session.teleport(reach(session.robot, start, home.rotation))
        along = home.rotation.T @ np.asarray(axis.direction)  # the tool axis that carries the pin's axis
        off, angle = [], []
        for _ in range(round(seconds * session.cfg.loop_hz)):
            obs = session.tick()
            off.append(np.linalg.norm(axis.offset(obs.tool_position)[1]))
            angle.append(np.arccos(np.clip((obs.tool_rotation @ along) @ np.asarray(axis.direction), -1, 1)))
    return np.array(off), np.array(angle)


def test_the_fixture_keeps_the_pin_on_the_hole_axis_while_the_operator_pushes_sideways() -> None:
    off, angle = _sideways_push("fixture", 0.0, 1.2)
    assert off.max() <= 0.002 and angle.max() <= 0.002, (off.max(), angle.max())
    free, _ = _sideways_push("none", 0.0, 1.2)
    assert free.max() > 0.1  # the same push without the fixture leaves the axis


def test_the_fixture_pulls_an_offset_tool_onto_the_axis_and_holds_it_there() -> None:
    off, _ = _sideways_push("fixture", 0.015, 3.0)
    assert off[0] > 0.01 and off[250:].max() <= 0.002, (off[0], off[250:].max())


def test_the_fixture_moves_nothing_without_the_operators_input() -> None:
    axis = GuideAxis("hole", (0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    chain = make_chain(WorldAids(guide=axis), ["fixture"])
    ctx = AidContext(0.01, np.array([0.01, -0.2, 0.0]), np.eye(3))
    assert np.array_equal(chain.apply(np.zeros(6), ctx).twist, np.zeros(6))
    pushed = chain.apply(np.array([0.1, 0.0, 0.0, 0.0, 0.0, 0.0]), ctx)  # sideways only: pulled back, not along
    assert pushed.aid == "fixture" and pushed.twist[0] < 0 and abs(pushed.twist[1]) < 1e-12
    outside = AidContext(0.01, np.array([0.2, -0.2, 0.0]), np.eye(3))  # beyond the 5 cm capture radius
    assert np.array_equal(chain.apply(np.ones(6), outside).twist, np.ones(6))


# -- keep-out zones -----------------------------------------------------------------------------------------
class RandomWalk(Driver):
    """A seeded random-walk operator (Ornstein-Uhlenbeck twist with a drift), dead-man held."""

    name = "random_walk"

    def __init__(self, drift: np.ndarray, seed: int = 0) -> None:
        self.drift, self.rng, self.twist = np.asarray(drift, float), np.random.default_rng(seed), np.zeros(6)

    def connect(self) -> None:
        return None

    def disconnect(self) -> None:
        return None

    @property
    def health(self) -> Health:
        return Health(HealthState.OK)

    def poll(self, now_s: float, obs: Observation | None) -> OperatorCommand:
        self.twist += 0.1 * (self.drift - self.twist) + 0.15 * self.rng.normal(size=6)
        return OperatorCommand(timestamp_s=now_s, enable=True, twist=tuple(np.clip(self.twist, -1, 1)))


class ZonedWorld(EmptyWorld):
    """The empty world with a box 0.2 m ahead of the tool's home and a plane 0.25 m to its right."""

    def __init__(self, home: np.ndarray) -> None:
        self.zones = (KeepOutBox("box", tuple(home + np.array([0.0, 0.35, 0.0])), (0.15, 0.15, 0.15)),
                      KeepOutPlane("side", tuple(home + np.array([0.25, 0.0, 0.0])), (-1.0, 0.0, 0.0)))

    def keep_out(self) -> tuple:
        return (*super().keep_out(), *self.zones)


def _worst_clearance(aids: str, seed: int) -> float:
    """The smallest clearance [m] of the gripper's corners and the tool point from any zone over 2.5 s."""
    home = RobotModel(SessionConfig().urdf, "tool").fk(RobotModel(SessionConfig().urdf, "tool").home).position
    world = ZonedWorld(home)
    worst = np.inf
    with Session(_cfg(aids), driver=RandomWalk([0.4, 0.8, 0.0, 0.0, 0.0, 0.3], seed), world=world) as session:
        geometry = ArmGeometry(session.robot)
        for _ in range(250):
            session.tick()
            kin = session.kinematics
            points = np.vstack([kin.pose.position, geometry.hand_corners(kin.q_true, kin.finger_travel_m)])
            worst = min(worst, *(float(z.distances(points)[0].min()) for z in world.keep_out()))
    return worst


def test_the_tool_never_enters_a_keep_out_zone_under_a_random_walk_operator() -> None:
    assert _worst_clearance("keepout", 0) >= 0.0
    assert _worst_clearance("none", 0) < -0.05  # the same walk without the aid goes in


def test_a_held_object_never_enters_a_keep_out_plane() -> None:
    """Kinematic: a 0.6 m capsule held 0.3 m ahead of the tool, random twists, a wall and a floor."""
    capsule = Shape("capsule", (0.076, 0.45), (0.0, 0.3, 0.0), (-0.7071068, 0.0, 0.0, 0.7071068))
    local, radii = guard_spheres((capsule,))
    zones = (KeepOutPlane("wall", (0.0, 0.8, 0.0), (0.0, -1.0, 0.0)), KeepOutPlane("floor", (0, 0, -0.4), (0, 0, 1)))
    aid, rng, dt = KeepOutZones(zones), np.random.default_rng(5), 0.01
    p, rot = np.zeros(3), np.eye(3)
    worst = np.inf
    for _ in range(1500):
        twist = np.concatenate([rng.normal(0.1, 0.25, 3) * [0.3, 1.0, 0.5], rng.normal(0.0, 0.5, 3)])
        ctx = AidContext(dt, p, rot, guard_points=p + local @ rot.T, guard_radii=radii)
        safe, _ = aid.apply(twist, ctx)
        p, rot = p + safe[:3] * dt, pin.exp3(safe[3:] * dt) @ rot
        ends = p + (np.array([[0, 0, -0.225], [0, 0, 0.225]]) @ capsule.rotation().T + capsule.position) @ rot.T
        worst = min(worst, *(float((zone.distances(ends)[0] - 0.076).min()) for zone in zones))
    assert 0.0 <= worst < 0.02  # it reached the zones and stayed out


# -- proximity slow-down ------------------------------------------------------------------------------------
class WallWorld(EmptyWorld):
    """The empty world with a wall 0.45 m ahead of the tool's home; the floor is not watched."""

    def __init__(self, wall_y: float) -> None:
        self.wall_y = wall_y

    def build(self, sim: Sim) -> None:
        super().build(sim)
        self.shapes = (Shape("box", (1.0, 0.05, 1.5)),)
        self.wall = create_body(sim.client, self.shapes, 0.0, (1.3, self.wall_y + 0.05, 1.5))

    def bodies(self) -> list[WorldBody]:
        return [WorldBody("wall", self.wall, -1, self.shapes, static=True)]

    def proximity(self) -> ProximityDistances:
        return ProximityDistances(slow_down_m=0.30, stop_m=0.05, ignore=("floor",))


def _wall_session(aids: str, driver: Driver) -> Session:
    home = RobotModel(SessionConfig().urdf, "tool").fk(RobotModel(SessionConfig().urdf, "tool").home).position
    return Session(_cfg(aids), driver=driver, world=WallWorld(home[1] + 0.45))


def test_proximity_slows_the_approach_smoothly_and_stops_short_of_the_wall() -> None:
    for aids, expect_contact in (("proximity", False), ("none", True)):
        with _wall_session(aids, ConstantDriver(enable=True, twist=(0.0, 1.0, 0.0, 0.0, 0.0, 0.0))) as session:
            gaps, speeds = [], []
            for _ in range(300):
                obs = session.tick()
                near = session.sim.closest_points(session.sim.arm_id, [session.world.wall], 1.0)
                gaps.append(near[0].distance_m if near else 1.0)
                speeds.append(session.kinematics.achieved_twist[1])
            gaps, speeds = np.array(gaps), np.array(speeds)
            assert (obs.in_contact or gaps.min() < 0.002) == expect_contact, (aids, gaps.min())
        if not expect_contact:
            assert 0.048 <= gaps.min() < 0.1 and speeds[-1] < 0.1 * speeds[0], (gaps.min(), speeds[-1], speeds[0])
            slowing = (gaps < 0.3) & (gaps > 0.06)
            assert np.all(np.diff(speeds[slowing]) <= 1e-6)  # the speed only falls on the way in


def test_proximity_never_slows_motion_away_from_the_wall(rng: np.random.Generator) -> None:
    driver = ConstantDriver(enable=True)
    with _wall_session("proximity", driver) as session:
        home = session.home_pose
        q_near = reach(session.robot, home.position + np.array([0.0, 0.32, 0.0]), home.rotation)
        slowed_toward = 0
        for _ in range(40):
            v = rng.normal(size=3)
            v[1] = -abs(v[1]) - 0.3 * np.linalg.norm(v)  # away from the wall, any sideways or vertical part
            for sign in (1.0, -1.0):  # away, then the mirror image toward the wall
                twist = np.concatenate([np.clip(sign * v / np.abs(v).max(), -1, 1), np.zeros(3)])
                driver.fields["twist"] = tuple(twist)
                session.teleport(q_near)
                session.tick()
                aided = session.aids.last
                if sign > 0:
                    assert aided.severity == 0.0 and np.array_equal(aided.twist, session.aids.operator_twist)
                else:
                    slowed_toward += aided.severity > 0
        assert slowed_toward == 40


# -- contracts ----------------------------------------------------------------------------------------------
def test_aid_names_and_world_declarations_are_validated() -> None:
    assert parse_aids("fixture+keepout") == ("fixture", "keepout") and parse_aids("none") == ()
    with pytest.raises(ConfigError, match="fixture, proximity, keepout, predict, smooth"):
        parse_aids("fixture+bogus")
    with pytest.raises(ConfigError, match="--pedal-mode"):
        AidsConfig(pedal_mode="or")
    with pytest.raises(UnknownNameError):
        make_chain(WorldAids(), ["predict"])  # a hook, not a twist aid
    with pytest.raises(ConfigError):
        KeepOutPlane("bad", (0, 0, 0), (0, 0, 0))
    with pytest.raises(ConfigError):
        ProximityDistances(slow_down_m=0.1, stop_m=0.2)
    assert AIDS.names() == ["fixture", "proximity", "keepout"]
    pin_world = PinPlaceWorld()
    assert [z.name for z in pin_world.keep_out()] == ["floor", "wall"] and pin_world.guide() is not None


def test_a_non_finite_aid_output_stops_the_motion() -> None:
    chain = make_chain(WorldAids(keep_out=(KeepOutPlane("floor", (0, 0, 0), (0, 0, 1)),)), ["keepout"])
    ctx = AidContext(0.01, np.zeros(3), np.eye(3), guard_points=np.array([[0.0, 0.0, np.nan]]),
                     guard_radii=np.zeros(1))
    result = chain.apply(np.ones(6), ctx)
    assert np.array_equal(result.twist, np.zeros(6)) and result.severity == 1.0

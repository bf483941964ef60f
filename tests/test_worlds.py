"""Task worlds end to end: the scripted operator completes them, success detection rejects near misses, the
collision chain holds together, and runs are deterministic."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from app.core.config import SessionConfig
from app.robot.physics import Sim
from app.robot.robot_model import RobotModel
from app.session.context import TickContext
from app.session.hooks import SessionHook
from app.session.loop import Session
from drivers.scripted import ScriptedConfig
from drivers.scripted.driver import ScriptedDriver
from tests.conftest import HMM_URDF, ConstantDriver
from worlds.hoist_chain import ChainConfig
from worlds.hoist_chain.world import HoistChainWorld
from worlds.pin_place.world import FRONT_Y, GRASP_FROM_TAIL_M, HOLE_AXIS, PinPlaceWorld
from worlds.primitives import quat_about

# The plans at a brisker pace than the defaults (the operator's stick gain and speeds), to keep CI short.
FAST = {"max_linear_mps": 0.4, "max_angular_radps": 0.8}
TASKS = [("pin_place", "-", "seed"), ("pin_place", "-", "pinv"), ("hoist_chain", "simple", "seed"),
         ("hoist_chain", "simple", "pinv"), ("hoist_chain", "collision", "seed"), ("hoist_chain", "collision", "pinv")]
GAP_LIMIT_M = 0.02  # [m] documented: neighbouring links stay within this of their taut pitch
ENERGY_LIMIT_J = 2000.0  # [J] the chain's kinetic energy when pushed at full speed stays far below a blow-up


def _cfg(world: str, resolver: str = "seed", actuators: str = "ideal", seed: int = 0, duration: float = 60.0,
         chain: str | None = None) -> SessionConfig:
    return SessionConfig(world=world, resolver=resolver, actuators=actuators, seed=seed, duration_s=duration,
                         driver_config=ScriptedConfig(full_stick_at_m=0.05, full_stick_at_rad=0.12),
                         world_config=None if chain is None else ChainConfig(model=chain), **FAST)


class ChainWatch(SessionHook):
    """Largest neighbour gap beyond the pitch [m] and kinetic energy [J] the chain shows during a session."""

    def __init__(self) -> None:
        self.gap_m, self.energy_j = -1.0, 0.0

    def after_tick(self, ctx: TickContext) -> None:
        d = ctx.task.details
        self.gap_m = max(self.gap_m, d["max_link_gap_m"])
        self.energy_j = max(self.energy_j, d["kinetic_energy_j"])


def _flags(chain: str) -> dict[str, str]:
    return {} if chain == "-" else {"chain": chain}


@pytest.mark.parametrize(("world", "chain", "resolver"), TASKS)
def test_scripted_operator_completes_the_task(world: str, chain: str, resolver: str) -> None:
    watch = ChainWatch()
    with Session(_cfg(world, resolver, **_flags(chain)), hooks=[watch] if chain == "collision" else []) as session:
        m = session.run()
    assert m["end_reason"] == "success" and m["success"], m["task"]
    assert m["completion_time_s"] == pytest.approx(m["sim_time_s"])
    assert 0 < m["time_to_grasp_s"] < m["completion_time_s"]
    assert m["drops"] == 0 and m["collisions"] == 0
    assert m["grasps"] == m["releases"] == (1 if world == "pin_place" else 3)
    assert m["tool_path_m"] > 1.0
    kinds = [e["kind"] for e in m["events"]]
    assert "grasp" in kinds and "release" in kinds and kinds[-1] == "task"
    details = m["task"]["details_at_success"]
    if world == "pin_place":
        assert details["plates_through"] == 2 and details["misalignment_deg"] <= 3.0
    else:
        assert abs(details["rotation_deg"] - 180.0) <= 10.0 and details["seat_depth_m"] >= 0.05
    if chain == "collision":  # interlocked links never part and the contact stack never blows up
        assert watch.gap_m <= GAP_LIMIT_M and watch.energy_j < ENERGY_LIMIT_J


def test_pin_place_with_hydraulic_actuators() -> None:
    with Session(_cfg("pin_place", actuators="hydraulic")) as session:
        m = session.run()
    assert m["end_reason"] == "success", m["task"]


@pytest.fixture(scope="module")
def pin_world() -> PinPlaceWorld:
    sim = Sim(RobotModel(HMM_URDF, "tool"))
    world = PinPlaceWorld()
    world.build(sim)
    world.reset(0)
    yield world
    sim.close()


def _pin_at(world: PinPlaceWorld, front_y: float, tilt_deg: float = 0.0, drop_m: float = 0.0) -> bool:
    """Whether a pin whose full-diameter part ends at ``front_y`` [m], tilted about x by ``tilt_deg`` through the
    clevis centre and lowered by ``drop_m`` [m], counts as placed."""
    c = world.config
    tilt = math.radians(tilt_deg)
    axis = np.array([0.0, math.cos(tilt), math.sin(tilt)])
    mid = np.array([HOLE_AXIS[0], (FRONT_Y + world.back_face_y) / 2, HOLE_AXIS[1] - drop_m])
    half = c.pin_length_m / 2 - c.pin_diameter_m / 2
    centre = mid + axis * ((front_y - mid[1]) / axis[1] - half)
    return world.placed(world.insertion(centre, np.array(quat_about((1, 0, 0), -math.pi / 2 + tilt))))


def test_pin_detection_rejects_near_misses(pin_world: PinPlaceWorld) -> None:
    c = pin_world.config
    through = pin_world.back_face_y + 0.05
    assert _pin_at(pin_world, through)  # the reference: centred, through both plates
    assert not _pin_at(pin_world, FRONT_Y + c.plate_thickness_m + 0.05)  # through the front plate only
    assert not _pin_at(pin_world, through, tilt_deg=2 * c.angle_tol_deg)  # twice the angle tolerance
    assert _pin_at(pin_world, through, tilt_deg=0.5 * c.angle_tol_deg)
    assert not _pin_at(pin_world, through, drop_m=2 * c.offset_tol_m)  # off the hole axis


def test_pin_that_falls_out_after_release_is_no_success() -> None:
    """The operator lets go with only the pin's nose in the front hole: it tips out and the world says so."""
    cfg = _cfg("pin_place", duration=30.0)
    with Session(cfg) as probe:
        plan, length = probe.plan, probe.world.config.pin_length_m
    shallow_y = FRONT_Y + 0.04 - (length - GRASP_FROM_TAIL_M)  # tool y [m] with the round nose 4 cm in
    short = []
    for wp in plan:
        if wp.label in ("insert", "let go", "retreat"):
            back = 0.15 if wp.label == "retreat" else 0.0
            wp = replace(wp, position=np.array([wp.position[0], shallow_y - back, wp.position[2]]),
                         dwell_s=wp.dwell_s + (1.5 if wp.label == "retreat" else 0.0))
        short.append(wp)
    with Session(cfg, driver=ScriptedDriver(short)) as session:
        m = session.run()
        pin_z = session.sim.client.getBasePositionAndOrientation(session.world.pin)[0][2]
    assert m["end_reason"] == "driver_finished" and not m["success"]
    assert m["releases"] == 1 and m["task"]["phase"] != "done"
    assert pin_z < HOLE_AXIS[1] - 0.3  # it fell


@pytest.fixture(scope="module")
def chain_world() -> HoistChainWorld:
    sim = Sim(RobotModel(HMM_URDF, "tool"))
    world = HoistChainWorld(ChainConfig(model="collision"))
    world.build(sim)
    world.reset(0)
    yield world
    sim.close()


def test_chain_detection_rejects_a_quarter_turn_and_counts_whole_turns(chain_world: HoistChainWorld) -> None:
    task = chain_world.task
    centre, quat = chain_world.chain.link_poses()[0]

    def turned(deg: float, lift: float = 0.0) -> np.ndarray:
        q = np.array(quat_about((0, 0, 1), math.radians(deg)))
        return task.seated(task.measure(centre + np.array([0.0, 0.0, lift]), _mul(q, quat)))

    assert turned(0.0) and turned(180.0) and turned(175.0)
    assert not turned(90.0)  # a quarter turn does not fit the slot
    assert not turned(180.0 - 2 * chain_world.config.rotation_tol_deg)
    assert not turned(180.0, lift=0.10)  # above the plates, not in the clevis
    body = chain_world.chain.links[0]
    client = chain_world.chain.client
    task.reset()
    for deg in range(0, 361, 10):  # turning the link a full turn in place: 360 degrees, not 0
        client.resetBasePositionAndOrientation(body, centre, _mul(np.array(quat_about((0, 0, 1),
                                                                                     math.radians(deg))), quat))
        status = task.status(0.0)
    assert status.details["rotation_deg"] == pytest.approx(360.0, abs=0.5)
    assert not status.success
    chain_world.reset(0)


@pytest.mark.parametrize("model", ["simple", "collision"])
def test_the_chain_read_once_a_tick_agrees_with_its_per_link_queries(model: str) -> None:
    """The task's batched link states are the model's link poses and velocities, and its kinetic energy is
    sum(m v^2 / 2 + w_link^T I w_link / 2) with the angular velocity in each link's axes."""
    sim = Sim(RobotModel(HMM_URDF, "tool"))
    try:
        world = HoistChainWorld(ChainConfig(model=model))
        world.build(sim)
        world.reset(0)
        chain, c = world.chain, sim.client
        body, hoist = chain.hoist_axis
        c.resetJointState(body, hoist, 0.0, 0.3)  # the hook bounces: every link moves
        if model == "simple":
            c.resetJointState(chain.body, 1, 0.0, 1.0)  # and the swivel turns the chain
        else:
            for link in chain.links:  # free links: each swings and turns
                c.resetBaseVelocity(link, [0.2, 0.0, 0.3], [0.5, 0.2, 1.0])
        for _ in range(20):
            world.before_step(sim)
            sim.step()
        states = chain.link_states()
        poses, velocities = chain.link_poses(), chain.link_velocities()
        assert len(states) == len(poses) == world.config.links
        for (p, q, v, w), (pose_p, pose_q), vel in zip(states, poses, velocities, strict=True):
            assert np.array_equal(p, pose_p) and np.array_equal(q, pose_q)
            assert np.array_equal(np.concatenate([v, w]), vel)
        rot = [np.reshape(c.getMatrixFromQuaternion(q), (3, 3)) for _, q in poses]
        w_link = np.array([r.T @ vel[3:] for r, vel in zip(rot, velocities, strict=True)])
        energy = 0.5 * chain.link_mass_kg * np.sum(velocities[:, :3] ** 2) + 0.5 * np.sum(
            np.asarray(chain.link_inertia) * w_link ** 2)
        assert energy > 1.0 and world.task.kinetic_energy(states) == pytest.approx(energy, rel=1e-12)
    finally:
        sim.close()


def _mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of xyzw quaternions."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz])


def test_collision_chain_holds_together_when_the_arm_hits_it_at_full_speed() -> None:
    """The tool sweeps through the hanging chain as fast as the joints allow (1.5 s), 0.12 m behind its axis, so
    the palm (not only the fingers, whose touch of a graspable link is manipulation) strikes the links."""
    cfg = replace(_cfg("hoist_chain", "pinv", duration=1.5, chain="collision"), max_linear_mps=1.5)
    watch = ChainWatch()
    with Session(cfg, driver=ConstantDriver(enable=True, twist=(1.0, 0.0, 0.0, 0.0, 0.0, 0.0)),
                 hooks=[watch]) as session:
        last = session.teleport(_ik(session.robot, np.array([1.322 - 0.45, 1.85 + 0.12, 1.40]))).tool_position
        speed = 0.0
        while session.time_s < 1.5:
            obs = session.tick()
            speed = max(speed, float(np.linalg.norm(obs.tool_position - last)) / cfg.loop_dt_s)
            last = obs.tool_position
        moved = session.world.chain.link_poses()[0][0][0] - 1.322
        m = session.summary()
    assert speed > 1.0 and moved > 0.3  # it was hit hard
    assert watch.gap_m <= GAP_LIMIT_M and watch.energy_j < ENERGY_LIMIT_J
    assert m["collisions"] > 0 and m["peak_contact_force_N"] > 0  # the hit is counted, with its force
    assert [e["kind"] for e in m["events"]].count("collision") == m["collisions"]


def _ik(robot: RobotModel, target: np.ndarray) -> np.ndarray:
    """Joint angles putting the tool at ``target`` [m] with the home orientation (damped least squares)."""
    from app.robot.robot_model import rotation_error

    q = robot.home.copy()
    home_rot = robot.fk(q).rotation
    for _ in range(200):
        pose = robot.fk(q)
        err = np.concatenate([target - pose.position, rotation_error(home_rot, pose.rotation)])
        jac = robot.jacobian(q)
        q = np.clip(q + jac.T @ np.linalg.solve(jac @ jac.T + 1e-4 * np.eye(6), err), robot.lower, robot.upper)
    return q


def test_same_seed_and_input_give_the_same_result() -> None:
    results = []
    for _ in range(2):
        with Session(_cfg("pin_place", seed=3)) as session:
            m = session.run()
            pose = session.sim.client.getBasePositionAndOrientation(session.world.pin)
        results.append((m["success"], m["completion_time_s"], pose))
    assert results[0][0] and results[0] == results[1]


def test_recording_has_world_bodies_task_status_and_grasp_events(tmp_path) -> None:
    from rerun.chunk import RrdReader

    from app.recording.read import read_series

    rrd = tmp_path / "pin.rrd"
    cfg = replace(_cfg("pin_place", duration=6.0), record_path=rrd)
    with Session(cfg) as session:
        session.run()
    components: dict[str, set[str]] = {}
    rows: dict[str, int] = {}
    texts: list[str] = []
    for chunk in RrdReader(rrd).stream():
        batch = chunk.to_record_batch()
        components.setdefault(chunk.entity_path, set()).update(batch.schema.names)
        if "Transform3D:translation" in batch.schema.names:  # rows with a pose (others are null)
            poses = chunk.num_rows - batch.column("Transform3D:translation").null_count
            rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + poses
        if chunk.entity_path == "/events" and "TextLog:text" in batch.schema.names:
            texts += [str(v) for v in batch.column("TextLog:text").to_pylist()]
    assert "Capsules3D:radii" in components["/world/pin/capsules"]
    assert "Boxes3D:half_sizes" in components["/world/clevis/front_plate/boxes"]
    assert rows["/world/pin"] == 601  # its pose at the start and every tick
    assert rows["/world/wall"] == 1  # static bodies once
    series = read_series(rrd)
    for path in ("/telemetry/task/progress", "/telemetry/task/success", "/telemetry/task/insertion_depth_m"):
        assert len(series[path][0]) == 600, path  # every tick
    assert any("[grasp] pin grasped" in t for t in texts), texts

"""Grasping: the seed's contact-count rule, the weld and its payload, release, drops, and holding at full speed."""

from __future__ import annotations

import numpy as np
import pytest

from app.core.command import Gripper
from app.core.config import SessionConfig
from app.core.observation import Waypoint
from app.robot.physics import Sim
from app.robot.robot_model import RobotModel
from app.session.context import SessionInfo, TickContext
from app.session.grasp import GraspConfig, GraspManager
from app.session.hooks import SessionHook
from app.session.loop import Session
from drivers.scripted import ScriptedConfig
from drivers.scripted.driver import ScriptedDriver
from tests.conftest import HMM_URDF
from worlds.pin_place.world import PinPlaceWorld, pin_mass_kg


@pytest.fixture
def scene() -> tuple[Sim, PinPlaceWorld]:
    sim = Sim(RobotModel(HMM_URDF, "tool"))
    world = PinPlaceWorld()
    world.build(sim)
    world.reset(0)
    yield sim, world
    sim.close()


def _touch(sim: Sim, body: int, fingers: tuple[int, ...], distance_m: float = 0.0) -> list[tuple]:
    """Contact points as ``getContactPoints(bodyA=arm)`` reports them: each finger touching ``body``."""
    return [(0, sim.arm_id, body, f, -1, (0, 0, 0), (0, 0, 0), (1, 0, 0), distance_m, 100.0) for f in fingers]


def _palm_mass(sim: Sim) -> float:
    model = sim.robot.model
    return model.inertias[model.frames[model.getFrameId("palm")].parentJoint].mass


def test_grasp_needs_both_fingers_for_n_ticks_while_closing(scene: tuple[Sim, PinPlaceWorld]) -> None:
    sim, world = scene
    grasp = GraspManager(sim, world.bodies(), GraspConfig(contact_ticks=3))
    both, one = _touch(sim, world.pin, grasp.fingers), _touch(sim, world.pin, grasp.fingers[:1])
    assert grasp.update(Gripper.CLOSE, one) == [] and grasp.update(Gripper.CLOSE, one) == []
    assert grasp.update(Gripper.CLOSE, one) == []  # one finger is never a grasp
    assert grasp.update(Gripper.HOLD, both) == [] and grasp.update(Gripper.HOLD, both) == []
    assert grasp.update(Gripper.HOLD, both) == []  # not closing
    assert grasp.update(Gripper.CLOSE, _touch(sim, world.pin, grasp.fingers, 0.01)) == []  # 1 cm apart: no touch
    assert grasp.update(Gripper.CLOSE, both) == [] and grasp.update(Gripper.CLOSE, both) == []
    assert grasp.update(Gripper.CLOSE, []) == []  # the count restarts when contact is lost
    mass0 = _palm_mass(sim)
    events = [grasp.update(Gripper.CLOSE, both) for _ in range(3)]
    assert events[:2] == [[], []] and [e.kind for e in events[2]] == ["grasp"]
    assert grasp.held.name == "pin" and sim.client.getNumConstraints() == 1
    assert _palm_mass(sim) == pytest.approx(mass0 + pin_mass_kg(world.config))  # the payload is in the arm's model
    assert grasp.update(Gripper.CLOSE, both) == []  # held: no second grasp
    assert [e.kind for e in grasp.update(Gripper.OPEN, both)] == ["release"]
    assert grasp.held is None and sim.client.getNumConstraints() == 0
    assert _palm_mass(sim) == pytest.approx(mass0)


def test_friction_grasp_adds_nothing_and_drops_a_slipping_object(scene: tuple[Sim, PinPlaceWorld]) -> None:
    sim, world = scene
    grasp = GraspManager(sim, world.bodies(), GraspConfig(mode="friction", contact_ticks=2))
    both = _touch(sim, world.pin, grasp.fingers)
    mass0 = _palm_mass(sim)
    assert [e.kind for e in grasp.update(Gripper.CLOSE, both) + grasp.update(Gripper.CLOSE, both)] == ["grasp"]
    assert sim.client.getNumConstraints() == 0 and _palm_mass(sim) == mass0
    p, q = sim.client.getBasePositionAndOrientation(world.pin)
    sim.client.resetBasePositionAndOrientation(world.pin, np.array(p) - np.array([0.0, 0.0, 0.1]), q)  # it slips away
    assert [e.kind for e in grasp.update(Gripper.CLOSE, both)] == ["drop"]
    assert grasp.held is None


class PalmWatch(SessionHook):
    """While the pin is held: its largest departure [m] from its grasp pose in the palm (read from ``grasp``, the
    session's grasp manager, which the test hands it), and the tool speed."""

    def __init__(self) -> None:
        self.slip_m, self.speed_mps, self._last = 0.0, 0.0, None
        self.pin_z: list[tuple[float, float]] = []
        self.contact: list[tuple[bool, tuple[str, ...]]] = []  # per tick: in_contact, event kinds
        self.grasp: GraspManager | None = None

    def on_start(self, info: SessionInfo) -> None:
        self.sim = info.sim

    def after_tick(self, ctx: TickContext) -> None:
        grasp = self.grasp
        assert (grasp.held is not None) == ctx.feedback.holding  # the driver's feedback says what is held
        self.contact.append((ctx.observation.in_contact, tuple(e.kind for e in ctx.events)))
        if grasp.held is not None:
            p, _ = grasp.relative_pose(grasp.held)
            self.slip_m = max(self.slip_m, float(np.linalg.norm(p - grasp.grasp_pose[0])))
            if self._last is not None:
                self.speed_mps = max(self.speed_mps, float(np.linalg.norm(ctx.observation.tool_position - self._last))
                                     / ctx.dt_s)
            self._last = ctx.observation.tool_position.copy()
        pin = next(b.body_id for b in grasp.objects.values() if b.name == "pin")
        self.pin_z.append((ctx.time_s, self.sim.client.getBasePositionAndOrientation(pin)[0][2]))


def test_grasped_pin_stays_in_the_palm_at_full_speed_and_falls_when_let_go() -> None:
    cfg = SessionConfig(world="pin_place", resolver="pinv", actuators="ideal", duration_s=30.0, max_linear_mps=2.0,
                        driver_config=ScriptedConfig(full_stick_at_m=0.05, full_stick_at_rad=0.12))
    with Session(cfg) as probe:
        pick = probe.plan[:4]  # above the pin, down, close, lift
    lift = pick[-1].position
    rot = pick[-1].rotation
    dash = [Waypoint(lift + np.array(d), rot, tolerance_m=0.03, tolerance_rad=0.1, label="dash")
            for d in ((-0.45, -0.1, 0.35), (0.0, 0.0, 0.1), (-0.4, -0.1, 0.0))]  # clear of the clevis
    drop = [Waypoint(dash[-1].position, rot, Gripper.OPEN, 0.8, 0.05, 0.2, label="let go")]
    watch = PalmWatch()
    with Session(cfg, driver=ScriptedDriver(pick + dash + drop), hooks=[watch]) as session:
        watch.grasp = session.task.grasp
        m = session.run()
        let_go = next(e["time_s"] for e in m["events"] if e["kind"] == "release")
    assert m["grasps"] == 1 and m["drops"] == 0
    at = next(i for i, (_, kinds) in enumerate(watch.contact) if "grasp" in kinds)
    assert watch.contact[at - 1][0] and not watch.contact[at][0]  # the fingers on the pin are contact until the
    # grasp, and from the grasp's own tick on the held pin is not (no one-tick lag)
    assert watch.speed_mps > 0.8  # the joints' speed limits, not the command, set this pace
    assert watch.slip_m < 0.005
    z_at = dict(watch.pin_z)
    before = z_at[min(z_at, key=lambda t: abs(t - let_go))]
    after = z_at[min(z_at, key=lambda t: abs(t - let_go - 0.5))]
    assert before - after > 0.3  # free fall: about 1.2 m in 0.5 s, until the floor stops it

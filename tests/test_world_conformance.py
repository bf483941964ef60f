"""The World contract, checked for every registered world (worlds/base.py): it builds, resets twice to the same
state, steps 1 s without NaN and reports its status; its plan, bodies and settings (flags) are well formed."""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np
import pytest

from app.cli.flags import add_settings, build_settings
from app.core.config import SessionConfig
from app.core.observation import Waypoint
from app.robot.physics import Sim
from app.robot.robot_model import RobotModel
from tests.conftest import HMM_URDF
from worlds import get_world_plugin, world_names
from worlds.base import TaskStatus, World

# every registered world with its defaults, plus the other chain model
CASES = [(name, {}) for name in world_names()] + [("hoist_chain", {"model": "simple"})]


def _state(sim: Sim, world: World) -> np.ndarray:
    """Every world body's pose and velocity, and every joint of a multi-link world body, flattened."""
    c = sim.client
    out: list[float] = []
    for body in sorted({b.body_id for b in world.bodies()}):
        p, q = c.getBasePositionAndOrientation(body)
        v, w = c.getBaseVelocity(body)
        out += [*p, *q, *v, *w]
        out += [x for j in range(c.getNumJoints(body)) for x in c.getJointState(body, j)[:2]]
    return np.array(out)


def _build(name: str, flags: dict) -> tuple[Sim, World]:
    robot = RobotModel(HMM_URDF, "tool")
    sim = Sim(robot)
    plugin = get_world_plugin(name)
    world = plugin.make(replace(plugin.config_class(), **flags) if flags else None)
    world.build(sim)
    return sim, world


@pytest.mark.parametrize(("name", "flags"), CASES, ids=[f"{n}-{'-'.join(f.values()) or 'default'}" for n, f in CASES])
def test_world_conforms_to_the_contract(name: str, flags: dict) -> None:
    sim, world = _build(name, flags)
    try:
        robot = sim.robot
        for b in world.bodies():
            assert sim.client.getBodyInfo(b.body_id), b.name
            assert all(s.kind in ("box", "cylinder", "capsule") for s in b.shapes)
        world.reset(5)
        sim.reset_arm(robot.home)
        first = _state(sim, world)
        for _ in range(300):
            world.before_step(sim)
            sim.step()
        world.reset(5)
        sim.reset_arm(robot.home)
        np.testing.assert_allclose(_state(sim, world), first, atol=1e-9)
        for k in range(1000):  # 1 s, the arm's motors off: it falls on the world
            world.before_step(sim)
            sim.step()
            if k % 10 == 0:
                status = world.status(sim)
                assert isinstance(status, TaskStatus) and isinstance(status.success, bool)
                assert 0.0 <= status.progress <= 1.0 and status.phase
                assert all(np.isfinite(float(v)) for v in status.details.values()), status.details
        assert np.all(np.isfinite(_state(sim, world)))
        plan = world.plan(robot.fk(robot.home))
        assert plan and all(isinstance(wp, Waypoint) for wp in plan)
        for wp in plan:
            assert wp.position.shape == (3,) and np.all(np.isfinite(wp.position))
            if wp.rotation is not None:
                np.testing.assert_allclose(wp.rotation @ wp.rotation.T, np.eye(3), atol=1e-9)
    finally:
        sim.close()


def test_world_flags_coexist_and_feed_the_factories() -> None:
    parser = argparse.ArgumentParser()
    add_settings(parser, SessionConfig)
    for name in world_names():  # one parser holds every world's flags (argparse refuses duplicates)
        plugin = get_world_plugin(name)
        if plugin.config_class is not None:
            add_settings(parser, plugin.config_class)
    args = parser.parse_args([])
    for name in world_names():
        plugin = get_world_plugin(name)
        config = None if plugin.config_class is None else build_settings(plugin.config_class, args)
        assert config == (None if plugin.config_class is None else plugin.config_class())
        assert isinstance(plugin.make(config), World)
        assert isinstance(plugin.make(None), World)
    args = parser.parse_args(["--hoist-chain", "simple", "--pin-diameter", "0.1", "--grasp", "friction"])
    chain, pin = (get_world_plugin(n) for n in ("hoist_chain", "pin_place"))
    assert chain.make(build_settings(chain.config_class, args)).config.model == "simple"
    assert pin.make(build_settings(pin.config_class, args)).config.pin_diameter_m == 0.1

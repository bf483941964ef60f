"""The World contract (worlds/base.py), checked for every registered world by the library checker
:mod:`worlds.conformance` (which a third party runs on its own world), and the checker itself; the worlds' CLI
flags are well formed."""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np
import pytest

from app.cli.flags import add_settings, build_settings
from app.core.aids import ProximityDistances
from app.core.config import SessionConfig
from app.core.errors import ConformanceError
from app.robot.physics import Sim
from worlds import get_world_plugin, world_names
from worlds.base import TaskStatus, World, WorldBody
from worlds.conformance import check_world
from worlds.empty import EmptyWorld
from worlds.primitives import Shape

# every registered world with its defaults, plus the other chain model
CASES = [(name, {}) for name in world_names()] + [("hoist_chain", {"model": "simple"})]


@pytest.mark.parametrize(("name", "flags"), CASES, ids=[f"{n}-{'-'.join(f.values()) or 'default'}" for n, f in CASES])
def test_world_conforms_to_the_contract(name: str, flags: dict) -> None:
    plugin = get_world_plugin(name)
    check_world(plugin.make(replace(plugin.config_class(), **flags) if flags else None))


class Forgetful(EmptyWorld):
    """A world with a box dropped from 0.5 m whose reset forgets to put it back."""

    def build(self, sim: Sim) -> None:
        super().build(sim)
        c = self.client = sim.client
        self.box = c.createMultiBody(1.0, c.createCollisionShape(c.GEOM_BOX, halfExtents=[0.1] * 3),
                                     basePosition=[2.0, 0.0, 0.5])

    def bodies(self) -> list[WorldBody]:
        return [WorldBody("box", self.box, shapes=(Shape("box", (0.1, 0.1, 0.1)),))]


class Resetting(Forgetful):
    """The same world, reset right: the box back at its start, at rest."""

    def reset(self, seed: int) -> None:
        super().reset(seed)
        self.client.resetBasePositionAndOrientation(self.box, [2.0, 0.0, 0.5], [0, 0, 0, 1])
        self.client.resetBaseVelocity(self.box, [0, 0, 0], [0, 0, 0])


class Twins(Resetting):
    def bodies(self) -> list[WorldBody]:
        return [WorldBody("box", self.box), WorldBody("box", self.box)]


class Pointless(Resetting):
    def camera_target(self) -> np.ndarray:
        return np.array([np.inf, 0.0, 0.0])


class Unwatched(Resetting):
    def proximity(self) -> ProximityDistances:
        return ProximityDistances(ignore=("wal",))


class BadStatus(EmptyWorld):
    def status(self, sim: Sim) -> TaskStatus:
        return TaskStatus(progress=1.5, phase="overdone")


def test_the_checker_catches_a_broken_world() -> None:
    check_world(Resetting())  # the reference passes
    with pytest.raises(ConformanceError, match="twice gave different states"):
        check_world(Forgetful())
    with pytest.raises(ConformanceError, match="unique"):
        check_world(Twins())
    with pytest.raises(ConformanceError, match=r"progress must lie in \[0, 1\]"):
        check_world(BadStatus())
    with pytest.raises(ConformanceError, match="camera_target"):
        check_world(Pointless())
    with pytest.raises(ConformanceError, match=r"ignore names \['wal'\]"):
        check_world(Unwatched())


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

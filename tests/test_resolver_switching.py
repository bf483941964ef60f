"""Switching resolver or command frame mid-session (ideal actuators): joint velocity settles within one tick."""

from __future__ import annotations

import numpy as np
import pytest

from app.core.config import SessionConfig
from app.core.errors import UnknownNameError
from app.session.hooks import SessionHook
from app.session.loop import Session
from tests.conftest import ConstantDriver

TWIST = (0.5, -0.4, 0.3, 0.0, 0.0, 0.0)  # normalised, linear only: the tool keeps its orientation
POSE = np.array([0.3, 0.25, -0.2, 0.5, 0.2, -0.3, 0.1])


def _jumps(qd: list[np.ndarray], limit: np.ndarray) -> np.ndarray:
    """Per-tick change of the measured joint velocities as a share of each joint's limit, max over joints."""
    return np.max(np.abs(np.diff(np.array(qd), axis=0)) / limit, axis=1)


def _settled(jumps: np.ndarray, switch: int, steady: float) -> None:
    """Only the tick that carries the switch may change the joint velocity by more than steady motion does."""
    big = np.flatnonzero(jumps > 3 * steady + 1e-3)
    assert np.all((big >= switch - 1) & (big <= switch)), (big, switch, jumps[switch - 3: switch + 4])


@pytest.mark.parametrize(("before", "after"), [("seed", "pinv"), ("pinv", "seed"), ("dls", "seed-mix")])
def test_switching_resolver_mid_session(before: str, after: str) -> None:
    driver = ConstantDriver(enable=True, twist=TWIST, speed_scale=0.4)
    with Session(SessionConfig(resolver=before, actuators="ideal", duration_s=None), driver=driver) as session:
        session.teleport(POSE)
        qd = [session.tick().qd for _ in range(30)]
        steady = float(np.max(_jumps(qd[5:], session.robot.velocity_limit)))
        session.set_resolver(after)
        qd += [session.tick().qd for _ in range(30)]
    _settled(_jumps(qd, session.robot.velocity_limit), 30, steady)


def test_switching_frame_mid_session() -> None:
    driver = ConstantDriver(enable=True, twist=TWIST, speed_scale=0.4)
    with Session(SessionConfig(resolver="seed", actuators="ideal", duration_s=None), driver=driver) as session:
        session.teleport(POSE)
        limit = session.robot.velocity_limit
        qd = [session.tick().qd for _ in range(30)]
        steady = float(np.max(_jumps(qd[5:], limit)))
        # The same physical twist expressed in the tool frame: no change at all.
        rotation = session.observation.tool_rotation
        driver.fields.update(frame="tool", twist=tuple(np.concatenate([rotation.T @ np.array(TWIST[:3]), [0, 0, 0]])))
        qd += [session.tick().qd for _ in range(30)]
        assert np.max(_jumps(qd, limit)[25:]) <= 3 * steady + 1e-3
        # The same numbers read in the tool frame: a different motion, reached within one tick.
        driver.fields.update(twist=TWIST)
        qd += [session.tick().qd for _ in range(30)]
        moved_to = session.robot.fk(session.observation.q).rotation
    np.testing.assert_allclose(moved_to, rotation, atol=1e-3)  # the tool kept its orientation throughout
    jumps = _jumps(qd, limit)
    assert jumps[59] > 3 * steady + 1e-3  # the command really changed
    _settled(jumps, 60, steady)


class Candidates(SessionHook):
    """The resolver's chosen candidate of every tick (the seed resolver's locked joint; -1 for pinv)."""

    def __init__(self) -> None:
        self.seen: list[int] = []

    def after_tick(self, ctx) -> None:
        self.seen.append(ctx.candidate)


def test_set_resolver_switches_the_resolver_the_next_tick_uses() -> None:
    driver, seen = ConstantDriver(enable=True, twist=TWIST, speed_scale=0.4), Candidates()
    with Session(SessionConfig(resolver="seed", actuators="ideal", duration_s=None), driver=driver,
                 hooks=[seen]) as session:
        session.teleport(POSE)
        for _ in range(10):
            session.tick()
        session.set_resolver("pinv")
        assert session.resolver.name == "pinv"
        for _ in range(10):
            session.tick()
        with pytest.raises(UnknownNameError, match="choose one of"):
            session.set_resolver("nope")
        assert session.resolver.name == "pinv"  # an unknown name keeps the resolver in use
        session.tick()
    assert all(c >= 0 for c in seen.seen[:10])  # the seed resolver locks a joint every tick
    assert seen.seen[10:] == [-1] * 11  # from the very next tick on, the pseudoinverse (no candidate)

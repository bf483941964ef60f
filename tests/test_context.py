"""What hooks get from the loop: SessionInfo once, a frozen TickContext per tick (events since the last tick,
task status, latency, feedback), hooks in the given order, ``request_stop`` to end a run, and the console's
keys reaching a driver that asked for them."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from app.core.config import SessionConfig
from app.core.feedback import Feedback
from app.session.context import SessionInfo, TickContext
from app.session.hooks import SessionHook
from app.session.loop import Session
from app.session.telemetry import NullSink
from tests.conftest import ConstantDriver


class Log(SessionHook):
    """Keeps what it is handed; ``stop_at`` asks the session to stop after that tick index."""

    def __init__(self, name: str, order: list[str], stop_at: int | None = None) -> None:
        self.name, self.order, self.stop_at = name, order, stop_at
        self.info: SessionInfo | None = None
        self.ticks: list[TickContext] = []
        self.closed = False

    def on_start(self, info: SessionInfo) -> None:
        self.info = info

    def after_tick(self, ctx: TickContext) -> None:
        self.order.append(self.name)
        self.ticks.append(ctx)
        if ctx.tick == self.stop_at:
            ctx.request_stop(f"{self.name} has seen enough")

    def on_close(self) -> None:
        self.closed = True


def test_hooks_get_info_and_a_frozen_context_in_order_and_can_stop_the_run() -> None:
    order: list[str] = []
    first, second = Log("first", order), Log("second", order, stop_at=4)
    driver = ConstantDriver(enable=True, twist=(0.2, 0, 0, 0, 0, 0))
    with Session(SessionConfig(actuators="ideal", duration_s=5.0), driver=driver, hooks=[first, second]) as session:
        info = first.info
        assert info is second.info and isinstance(info.sink, NullSink)  # no recording: a sink that keeps nothing
        assert info.joint_names == tuple(session.robot.joint_names) and info.driver_name == "constant"
        assert info.world_name == "empty" and info.camera_target is None
        session.event("note", "between ticks")
        metrics = session.run()
    assert metrics["end_reason"] == "interrupted" and metrics["control_ticks"] == 5
    assert order == ["first", "second"] * 5  # the order they were given, every tick
    assert first.closed and second.closed
    ctx = first.ticks[0]
    with pytest.raises(dataclasses.FrozenInstanceError):
        ctx.time_s = 1.0  # type: ignore[misc]
    assert [c.tick for c in first.ticks] == list(range(5))
    assert ctx.time_s == pytest.approx(0.01) and ctx.dt_s == pytest.approx(0.01)
    assert [e.kind for e in ctx.events] == ["note"]  # an event logged before the tick, seen once
    assert all(not c.events for c in first.ticks[1:4])
    assert [e.text for e in first.ticks[4].events] == []  # the stop is logged after this tick's hooks ran
    assert metrics["events"][-1] == {"time_s": 0.05, "kind": "stop", "text": "second has seen enough"}
    assert all(c.latency_s == pytest.approx(0.0, abs=1e-12) for c in first.ticks)  # input acts the same tick
    assert isinstance(ctx.feedback, Feedback) and ctx.feedback.interface.state == "actuated"
    assert ctx.feedback.interface.colour == "orange" and ctx.feedback.manipulator.state == "active"
    distance = np.array(ctx.feedback.limit_distance_rad)  # [rad] to the nearer limit, per joint
    np.testing.assert_allclose(distance, np.minimum(ctx.observation.q - session.robot.lower,
                                                    session.robot.upper - ctx.observation.q))
    assert not ctx.feedback.in_contact and not ctx.feedback.holding and not ctx.feedback.fault
    assert ctx.task.progress == 0.0 and not ctx.task.success
    np.testing.assert_array_equal(ctx.kinematics.q_true, ctx.observation.q)
    np.testing.assert_allclose(ctx.kinematics.achieved_twist, ctx.kinematics.jacobian @ ctx.observation.qd)


class Keys(ConstantDriver):
    """A driver without buttons of its own: it asks the console for keys and keeps what it is told."""

    console_keys = ("space", "up")

    def __init__(self) -> None:
        super().__init__()
        self.pressed: list[frozenset[str]] = []

    def on_console_keys(self, pressed: frozenset[str]) -> None:
        self.pressed.append(pressed)


def test_console_feeds_the_keys_a_driver_asked_for() -> None:
    import pygame

    from app.operator.console import ConsoleHook

    driver = Keys()
    cfg = SessionConfig(actuators="ideal", duration_s=None, headless=False)
    with Session(cfg, driver=driver, hooks=[ConsoleHook()]) as session:
        def post(kind: int, key: int) -> frozenset[str]:
            pygame.event.post(pygame.event.Event(kind, key=key, mod=0))
            session.tick()
            return driver.pressed[-1]

        session.tick()
        assert driver.pressed == [frozenset()]
        assert post(pygame.KEYDOWN, pygame.K_SPACE) == {"space"}
        assert post(pygame.KEYDOWN, pygame.K_q) == {"space"}  # a key it did not ask for is not passed on
        assert post(pygame.KEYDOWN, pygame.K_UP) == {"space", "up"}
        session.tick()
        assert driver.pressed[-1] == {"space", "up"}  # held keys stay held from tick to tick
        assert post(pygame.KEYUP, pygame.K_SPACE) == {"up"}
        pygame.event.post(pygame.event.Event(pygame.WINDOWFOCUSLOST))
        session.tick()
        assert driver.pressed[-1] == frozenset()  # focus lost: nothing stays held
    assert len(driver.pressed) == 7  # one call per tick

"""The second-device dead-man (``--pedal``): a joystick pedal on a real SDL virtual joystick and a key pedal through
the console keys, ANDed with or replacing the driver's dead-man, with the fresh-press and watchdog rules."""

from __future__ import annotations

import numpy as np
import pytest

from app.core.aids_config import AidsConfig
from app.core.config import SessionConfig
from app.core.errors import ConfigError, DriverError
from app.session.loop import Session
from app.session.pedal import PedalDriver
from drivers.base import HealthState
from drivers.pedal import JoystickPedal, KeyPedal, make_source
from tests.conftest import ConstantDriver
from tests.sdl_virtual import VirtualPad

TWIST = (0.0, 0.5, 0.0, 0.0, 0.0, 0.0)


class Once(ConstantDriver):
    """Sends one command, then nothing new (a driver whose input does not change)."""

    def poll(self, now_s, obs):
        if getattr(self, "sent", False):
            return None
        self.sent = True
        return super().poll(now_s, obs)


@pytest.fixture
def pad():
    pad = VirtualPad("hmm test pedal").attach()
    yield pad
    pad.detach()


def _enable(driver: PedalDriver, t: float) -> bool:
    cmd = driver.poll(t, None)
    return bool(cmd is not None and cmd.enable)


def test_a_joystick_pedal_and_the_drivers_dead_man_both_enable_after_a_fresh_press(pad) -> None:
    inner = ConstantDriver(enable=True, twist=TWIST)
    driver = PedalDriver(inner, JoystickPedal(0, 0), "and", watchdog_s=0.2)
    pad.set_button("a", True)  # held while connecting: not a fresh press
    with driver:
        assert not _enable(driver, 0.0)
        pad.set_button("a", False)
        assert not _enable(driver, 0.01)
        pad.set_button("a", True)
        assert _enable(driver, 0.02)
        inner.fields["enable"] = False  # the driver's own dead-man released: AND
        assert not _enable(driver, 0.03)
        assert driver.raw_state()["pedal_pressed"] == 1.0


def test_an_unplugged_pedal_holds_for_the_watchdog_then_faults_and_needs_a_fresh_press(pad) -> None:
    driver = PedalDriver(ConstantDriver(enable=True, twist=TWIST), JoystickPedal(0, 0), "and", watchdog_s=0.2)
    with driver:
        pad.set_button("a", False)
        driver.poll(0.0, None)
        pad.set_button("a", True)
        assert _enable(driver, 0.01)
        pad.detach()
        assert _enable(driver, 0.15)  # within the watchdog: the last state holds
        assert not _enable(driver, 0.25) and driver.health.state is HealthState.FAULT
        assert driver.counters()["pedal_watchdog_trips"] == 1
        pad.attach()
        pad.set_button("a", True)  # plugged back in, already pressed
        assert not _enable(driver, 0.3) and driver.health.state is HealthState.OK
        pad.set_button("a", False)
        driver.poll(0.31, None)
        pad.set_button("a", True)
        assert _enable(driver, 0.32)


def test_a_replacing_pedal_enables_without_the_drivers_dead_man_and_a_release_reaches_the_loop_at_once(pad) -> None:
    driver = PedalDriver(Once(enable=False, twist=TWIST), JoystickPedal(0, 0), "replace")
    with driver:
        pad.set_button("a", False)
        first = driver.poll(0.0, None)
        assert first is not None and not first.enable
        pad.set_button("a", True)
        pressed = driver.poll(0.01, None)  # the inner driver sent nothing new: its last command, enabled
        assert pressed is not None and pressed.enable and pressed.timestamp_s == first.timestamp_s
        assert driver.poll(0.02, None) is None  # nothing changed
        pad.set_button("a", False)
        released = driver.poll(0.03, None)
        assert released is not None and not released.enable


def test_a_key_pedal_comes_through_the_console_keys_and_faults_when_they_stop() -> None:
    inner = ConstantDriver(enable=True, twist=TWIST)
    inner.console_keys = ("space",)
    driver = PedalDriver(inner, KeyPedal("f12"), "and", watchdog_s=0.1)
    assert driver.console_keys == ("space", "f12")
    with driver:
        assert not _enable(driver, 0.0)  # no reading yet
        driver.on_console_keys(frozenset())
        assert not _enable(driver, 0.01)
        driver.on_console_keys(frozenset({"f12"}))
        assert _enable(driver, 0.02)
        assert not _enable(driver, 0.2) and driver.health.state is HealthState.FAULT  # the console went quiet


def test_a_session_moves_the_arm_only_while_the_pedal_is_pressed(pad) -> None:
    cfg = SessionConfig(actuators="ideal", duration_s=None, aids=AidsConfig(pedal="joy:0:0"))
    with Session(cfg, driver=ConstantDriver(enable=True, twist=TWIST)) as session:
        assert isinstance(session.operator, PedalDriver)
        start = session.observation.tool_position
        for _ in range(20):
            session.tick()
        assert np.linalg.norm(session.observation.tool_position - start) < 1e-6
        pad.set_button("a", True)
        for _ in range(20):
            session.tick()
        assert session.observation.tool_position[1] - start[1] > 0.01


def test_pedal_sources_say_what_is_wrong() -> None:
    assert isinstance(make_source("key:f12"), KeyPedal) and isinstance(make_source("joy:1:3"), JoystickPedal)
    for bad in ("f12", "joy:a:1", "joy:1", "key:"):
        with pytest.raises(ConfigError, match="key:NAME"):
            make_source(bad)
    with pytest.raises(DriverError, match="plug the pedal in"):
        JoystickPedal(7, 0).open()
    with pytest.raises(DriverError, match="no key"):
        KeyPedal("nokey").open()

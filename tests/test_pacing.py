"""Pacing: a session whose driver is live (a person on a device, with wall-clock watchdogs) runs at the wall
clock even headless, so the arm moves at most one watchdog's worth of simulated time after the device goes
silent. Tested with the phone driver over UDP on 127.0.0.1 and a sender thread that stops."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from app.core.config import SessionConfig
from app.session.context import TickContext
from app.session.hooks import SessionHook
from app.session.loop import Session
from drivers import DRIVERS
from drivers.phone.driver import PhoneDriver
from drivers.phone.emulator import datagrams
from drivers.phone.packets import PhoneButtons
from drivers.phone.scripts import PhonePose
from tests.conftest import ConstantDriver

WATCHDOG_S = 0.25
SEND_S = 0.6  # [s] of wall time the phone streams (dead-man and forward held) before it goes silent
SEND_HZ = 50.0


class Trace(SessionHook):
    """Per tick: the wall clock [s], the loop time [s], the fastest joint speed [rad/s] and whether the loop acted
    on an enabled command."""

    def __init__(self) -> None:
        self.rows: list[tuple[float, float, float, bool]] = []

    def after_tick(self, ctx: TickContext) -> None:
        self.rows.append((time.monotonic(), ctx.time_s, float(np.max(np.abs(ctx.kinematics.qd_true))),
                          ctx.command.enable))


class Phone(threading.Thread):
    """Streams project-format packets with the dead-man and forward held for ``SEND_S``, then stops."""

    def __init__(self, port: int) -> None:
        super().__init__(daemon=True)
        import socket

        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.target = ("127.0.0.1", port)
        self.last_sent = 0.0  # time.monotonic() of the last datagram

    def run(self) -> None:
        pose = PhonePose(pitch=0.3, buttons=PhoneButtons(forward=True, actuate=True))
        t0 = time.monotonic()
        seq = 1
        while time.monotonic() - t0 < SEND_S:
            for data in datagrams(pose, "project", seq, time.monotonic(), None):
                self.sock.sendto(data, self.target)
            self.last_sent = time.monotonic()
            seq += 1
            time.sleep(1.0 / SEND_HZ)
        self.sock.close()


def test_the_devices_a_person_holds_are_live_and_scripts_and_replays_are_not() -> None:
    from drivers.gamepad.driver import GamepadDriver
    from drivers.keyboard import KeyboardDriver
    from drivers.master_arm.driver import MasterArmDriver
    from drivers.remote.driver import RemoteDriver
    from drivers.replay import ReplayDriver
    from drivers.scripted.driver import ScriptedDriver
    from drivers.spacemouse import SpaceMouseDriver

    classes = {"keyboard": KeyboardDriver, "gamepad": GamepadDriver, "spacemouse": SpaceMouseDriver,
               "master_arm": MasterArmDriver, "phone": PhoneDriver, "replay": ReplayDriver,
               "scripted": ScriptedDriver, "remote": RemoteDriver}
    assert set(classes) == set(DRIVERS.names())  # a new driver is classified here
    assert {name for name, cls in classes.items() if cls.live} == {"keyboard", "gamepad", "spacemouse",
                                                                    "master_arm", "phone", "remote"}
    assert not ConstantDriver.live


def test_a_headless_session_with_a_live_phone_stops_within_one_watchdog_of_simulated_time() -> None:
    driver = PhoneDriver(bind="127.0.0.1", port=0, watchdog_s=WATCHDOG_S)
    trace = Trace()
    cfg = SessionConfig(driver="phone", actuators="ideal", duration_s=SEND_S + 0.8)
    with Session(cfg, driver=driver, hooks=[trace]) as session:
        assert session.paced
        phone = Phone(driver.address[1])
        phone.start()
        metrics = session.run()
        phone.join(2.0)
    assert driver.counters()["accepted"] > 10
    wall = np.array([r[0] for r in trace.rows])
    sim = np.array([r[1] for r in trace.rows])
    speed = np.array([r[2] for r in trace.rows])
    enabled = np.array([r[3] for r in trace.rows])
    assert speed.max() > 0.01  # the phone moved the arm while it streamed
    silent_sim_s = np.interp(phone.last_sent, wall, sim)  # loop time when the phone went silent
    assert silent_sim_s < sim[-1] - 2 * WATCHDOG_S  # the session ran on well past the silence
    # a loop that fell behind the wall clock on a busy machine may catch up by as much as it lagged then
    lag_s = max(0.0, (phone.last_sent - wall[0]) - (silent_sim_s - sim[0]))
    for what, when in (("acted on the phone's command", sim[enabled]),
                       ("moved at over 5 % of its peak speed", sim[speed > 0.05 * speed.max()])):
        after_s = when.max() - silent_sim_s
        assert after_s <= WATCHDOG_S + 2 * cfg.loop_dt_s + lag_s, f"the loop {what} {after_s:.3f} s of loop time " \
            f"after the phone went silent (lagging the wall clock by {lag_s:.3f} s then)"
    ahead_s = (sim - sim[0]) - (wall - wall[0])  # loop time ahead of the wall clock [s]
    assert ahead_s.max() <= 2 * cfg.loop_dt_s  # paced: the loop never runs ahead of the wall clock
    assert metrics["sim_time_s"] == pytest.approx(cfg.duration_s)


def test_a_headless_session_with_a_script_is_not_paced() -> None:
    with Session(SessionConfig(actuators="ideal", duration_s=0.1), driver=ConstantDriver(enable=False)) as session:
        assert not session.paced
    with Session(SessionConfig(actuators="ideal", duration_s=0.1, headless=False),
                 driver=ConstantDriver(enable=False)) as session:
        assert session.paced  # interactive sessions always are

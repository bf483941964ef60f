"""The Driver contract (drivers/base.py), checked over every registered driver by the library checker
:mod:`drivers.conformance` (which a third party runs on its own driver), and the checker itself.

**Adding a driver.** A driver that needs hardware or a transport registers a *rig factory* in :data:`RIGS`:
``factory(ctx) -> DriverRig`` that builds the driver on a real transport (pty, UDP on 127.0.0.1, SDL virtual pad)
and says how to ask for motion and how to silence the input. Drivers without an entry are built with
``PLUGIN.make(ctx)`` and checked for lifecycle, timing and abilities only. A registered driver whose module
does not import fails every check.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

from app.core.errors import DriverError
from app.core.feedback import Feedback
from app.core.observation import Observation
from app.robot.robot_model import RobotModel
from drivers import DRIVER_MODULES, get_driver_plugin
from drivers.base import Driver, DriverContext, Health, HealthState
from drivers.conformance import (
    ConformanceError,
    DriverRig,
    check_abilities,
    check_driver,
    check_lifecycle,
    check_module,
    check_poll_timing,
    check_stale_input,
)
from tests.conftest import ConstantDriver
from worlds.empty import EmptyWorld

ROOT = Path(__file__).resolve().parent.parent
RigFactory = Callable[[DriverContext], DriverRig]


def _plain(ctx: DriverContext, name: str) -> DriverRig:
    driver = get_driver_plugin(name).make(ctx)
    return DriverRig(driver, driver.connect)


def _scripted(ctx: DriverContext) -> DriverRig:
    rig = _plain(ctx, "scripted")
    rig.start_motion = lambda: None  # it moves toward its first waypoint whenever it sees the arm
    return rig


def _keyboard(ctx: DriverContext) -> DriverRig:
    import pygame

    rig = _plain(ctx, "keyboard")

    def press() -> None:
        for key in (pygame.K_SPACE, pygame.K_w):
            pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=key, mod=0))

    rig.start_motion = press
    return rig


def _gamepad(ctx: DriverContext) -> DriverRig:
    from tests.sdl_virtual import VirtualPad

    pad = VirtualPad().attach()
    driver = get_driver_plugin("gamepad").make(ctx)

    def start() -> None:
        pad.set_button("leftshoulder", False)
        driver.poll(time.monotonic(), None)
        pad.set_button("leftshoulder", True)
        pad.set_axis("righty", -1.0)

    return DriverRig(driver, driver.connect, start, pad.detach, pad.detach)


class StreamingHid:
    """A SpaceMouse's HID stream: buttons on change, report 1 + 2 every 8 ms while the cap is off centre."""

    period_s = 0.008

    def __init__(self) -> None:
        self.pending: list[bytes] = []
        self.counts: tuple[int, ...] | None = None
        self._last_s = -np.inf

    def read(self, max_length: int) -> list[int]:
        if self.pending:
            return list(self.pending.pop(0))
        if self.counts is not None and time.monotonic() - self._last_s >= self.period_s:
            self._last_s = time.monotonic()
            body = b"".join(int(c).to_bytes(2, "little", signed=True) for c in self.counts)
            self.pending.append(b"\x02" + body[6:])
            return list(b"\x01" + body[:6])
        return []

    def close(self) -> None:
        self.counts = None


def _spacemouse(ctx: DriverContext) -> DriverRig:
    from drivers.spacemouse import SpaceMouseDriver

    hid = StreamingHid()
    config = get_driver_plugin("spacemouse").make(ctx).config
    driver = SpaceMouseDriver(config, opener=lambda: (hid, "SpaceNavigator (replayed HID stream)"))

    def start() -> None:
        hid.pending.append(bytes.fromhex("030100"))  # left button: dead-man
        hid.counts = (0, -350, 0, 0, 0, 0)  # pushed away from the user

    def silence() -> None:
        hid.counts = None  # the device stops reporting while the last state is off centre

    return DriverRig(driver, driver.connect, start, silence)


def _master_arm(ctx: DriverContext) -> DriverRig:
    from tests.device_rigs import MasterArmLink

    link = MasterArmLink()
    driver = link.driver()
    return DriverRig(driver, lambda: link.connect(driver), lambda: link.arm(driver), lambda: None, link.close)


def _phone(ctx: DriverContext) -> DriverRig:
    from drivers.phone.driver import PhoneDriver
    from drivers.phone.emulator import PhonePose, datagrams
    from drivers.phone.packets import PhoneButtons
    from tests.device_rigs import UdpSender

    driver = PhoneDriver(bind="127.0.0.1", port=0)
    senders: list[UdpSender] = []
    seq = iter(range(1, 1_000_000))

    def connect() -> None:
        driver.connect()
        senders.append(UdpSender(driver))

    def start() -> None:
        pose = PhonePose(buttons=PhoneButtons(forward=True, actuate=True))
        for data in datagrams(pose, "project", next(seq), time.monotonic(), None):
            senders[-1].send(data)

    def close() -> None:
        for sender in senders:
            sender.close()

    return DriverRig(driver, connect, start, lambda: None, close)


def _replay(ctx: DriverContext) -> DriverRig:
    import json
    import tempfile

    from app.core.command_log import FORMAT, VERSION, read_log
    from drivers.replay import ReplayDriver

    path = Path(tempfile.mkdtemp()) / "session.commands.jsonl"
    lines = [{"format": FORMAT, "version": VERSION, "stale_after_s": 0.25, "joints": len(ctx.joint_names)}]
    lines += [{"t": 0.01 * k, "c": {"ts": 0.01 * k, "enable": True, "twist": [0.5, 0, 0, 0, 0, 0]}} for k in range(100)]
    path.write_text("\n".join(json.dumps(x) for x in lines) + "\n")
    driver = ReplayDriver(read_log(path), len(ctx.joint_names))
    return DriverRig(driver, driver.connect)


# The hook: one rig factory per driver that needs hardware or a transport (or a way to ask for motion).
RIGS: dict[str, RigFactory] = {
    "scripted": _scripted,
    "keyboard": _keyboard,
    "gamepad": _gamepad,
    "spacemouse": _spacemouse,
    "master_arm": _master_arm,
    "phone": _phone,
    "replay": _replay,
}


# -- the checks, over every registered driver -----------------------------------------------------------------
@pytest.fixture(scope="module")
def arm() -> tuple[DriverContext, Observation]:
    robot = RobotModel(ROOT / "urdf" / "hmm_arm.urdf", "tool")
    home = robot.fk(robot.home)
    ctx = DriverContext(tuple(robot.joint_names), robot.lower, robot.upper, robot.home,
                        tuple(EmptyWorld().plan(home)))
    obs = Observation(time_s=0.0, q=robot.home.copy(), qd=np.zeros(robot.n), tool_position=home.position,
                      tool_rotation=home.rotation)
    return ctx, obs


@pytest.fixture
def rig(request: pytest.FixtureRequest, arm: tuple[DriverContext, Observation]) -> Iterator[DriverRig]:
    name = request.param
    get_driver_plugin(name)  # a registered driver whose module does not import fails here
    made = RIGS.get(name, lambda ctx: _plain(ctx, name))(arm[0])
    yield made
    made.driver.disconnect()
    made.close()


NAMES = list(DRIVER_MODULES)


def test_every_registered_driver_has_a_rig_or_needs_none() -> None:
    assert set(RIGS) == set(NAMES)  # a new driver gets a rig here, or is removed from this check on purpose


@pytest.mark.parametrize("name", NAMES)
def test_module_imports_only_the_layers_below(name: str) -> None:
    check_module(DRIVER_MODULES[name])


@pytest.mark.parametrize("rig", NAMES, indirect=True)
def test_lifecycle_twice(rig: DriverRig, arm: tuple[DriverContext, Observation]) -> None:
    check_lifecycle(rig, arm[1])


@pytest.mark.parametrize("rig", NAMES, indirect=True)
def test_poll_never_blocks(rig: DriverRig, arm: tuple[DriverContext, Observation]) -> None:
    check_poll_timing(rig, arm[1])


@pytest.mark.parametrize("rig", NAMES, indirect=True)
def test_stale_input_yields_no_motion(rig: DriverRig, arm: tuple[DriverContext, Observation]) -> None:
    if not check_stale_input(rig, arm[1]):
        pytest.skip(f"{rig.driver.name} reads its input afresh every poll; its input cannot go stale")


@pytest.mark.parametrize("rig", NAMES, indirect=True)
def test_optional_abilities(rig: DriverRig, arm: tuple[DriverContext, Observation]) -> None:
    check_abilities(rig, arm[1])


def test_spacemouse_without_a_device_fails_at_connect_with_a_clear_message(arm) -> None:
    hid = pytest.importorskip("hid")
    from drivers.spacemouse import PLUGIN, PRODUCTS

    if any((d["vendor_id"], d["product_id"]) in PRODUCTS for d in hid.enumerate()):
        pytest.skip("a SpaceMouse is plugged in")
    driver = PLUGIN.make(arm[0])
    with pytest.raises(DriverError, match=r"no 3Dconnexion SpaceMouse found.*plug it in"):
        driver.connect()


# -- the checker catches what it is for -----------------------------------------------------------------------
class Blocking(ConstantDriver):
    def poll(self, now_s: float, obs):
        time.sleep(0.003)  # waits for input
        return super().poll(now_s, obs)


class StillConnected(ConstantDriver):
    @property
    def health(self) -> Health:
        return Health(HealthState.OK)


class Restamping(ConstantDriver):
    """Stamps the last input it ever read with the time of each poll: stale input looks fresh."""

    def __init__(self) -> None:
        super().__init__(enable=True, twist=(0.5, 0, 0, 0, 0, 0))
        self.silent = False  # set when the input stops; it keeps sending the old deflection, stamped afresh


class BadRawState(ConstantDriver):
    def raw_state(self) -> dict[str, float]:
        return {"stick": "left"}  # type: ignore[dict-item]


class BadKeys(ConstantDriver):
    console_keys = ("space", "deadman")


class BadFeedback(ConstantDriver):
    def send_feedback(self, feedback: Feedback) -> None:
        if feedback.estop:
            raise ValueError("no LED for that")


def test_a_plain_driver_passes_and_the_staleness_check_is_reported_skipped() -> None:
    assert check_driver(ConstantDriver(enable=True, twist=(0.1, 0, 0, 0, 0, 0))) == ["stale_input"]


@pytest.mark.parametrize(("driver", "message"), [
    (Blocking(), "median poll"), (StillConnected(), "after disconnect"), (BadRawState(), "raw_state"),
    (BadKeys(), "'deadman' is no pygame key name")])
def test_the_checker_catches_a_broken_driver(driver: Driver, message: str) -> None:
    with pytest.raises(ConformanceError, match=message):
        check_driver(driver)


def test_the_checker_catches_feedback_a_driver_cannot_take() -> None:
    with pytest.raises(ValueError, match="no LED"):
        check_driver(BadFeedback())


def test_the_checker_catches_input_that_never_goes_stale() -> None:
    driver = Restamping()
    rig = DriverRig(driver, start_motion=lambda: None, go_silent=lambda: setattr(driver, "silent", True))
    with pytest.raises(ConformanceError, match="still commanded"):
        check_driver(rig)


def test_a_module_that_does_not_import_fails(tmp_path) -> None:
    with pytest.raises(ConformanceError, match="does not import cleanly"):
        check_module("drivers.no_such_driver")

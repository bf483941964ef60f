"""One conformance checker for the Driver contract (drivers/base.py), run over every registered driver.

Checks, per name in ``drivers.DRIVER_MODULES``:

* the module imports without pybullet (in a fresh interpreter: ``'pybullet' not in sys.modules``);
* lifecycle: connect / poll / disconnect / disconnect, twice; every command is an OperatorCommand stamped
  no later than the loop clock; health is DISCONNECTED after disconnecting;
* ``poll`` never blocks: median under 1 ms over 200 polls with live input; no single poll waits for input
  (max under 0.5 s: above scheduler jitter on a loaded 2-core CI machine, below any read timeout);
* stale input yields no motion: with motion asked for, the transport goes silent, and ``stale_after_s``
  later the command the loop would use (its own staleness rule) moves nothing;
* a hardware driver without its hardware fails at connect with a DriverError saying what to check.

**Adding a driver.** A driver that needs hardware or a transport registers a *rig factory* in :data:`RIGS`:
``factory(ctx) -> Rig`` that builds the driver on a real transport (pty, UDP on 127.0.0.1, SDL virtual pad)
and says how to ask for motion and how to silence the input. Drivers without an entry are built with
``PLUGIN.make(ctx)`` and checked for lifecycle and timing only. A registered module that does not exist yet
(or has no ``PLUGIN``) is skipped with the reason "module not written yet".
"""

from __future__ import annotations

import importlib
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from app.core.command import Mode, OperatorCommand
from app.core.errors import DriverError, HmmError
from app.core.observation import Observation
from app.robot.robot_model import RobotModel
from drivers import DRIVER_MODULES, get_driver_plugin
from drivers.base import Driver, DriverContext, Health, HealthState
from worlds.empty import EmptyWorld

ROOT = Path(__file__).resolve().parent.parent
POLL_BUDGET_S = 1e-3  # median poll time [s]
POLL_MAX_S = 0.5  # worst single poll [s]: a poll that waits for input blocks for a read timeout
MOTION_WAIT_S = 1.0  # how long [s] the input may take to produce motion


@dataclass
class Rig:
    """A driver on its transport. ``start_motion`` makes the input ask for motion (dead-man held and a
    deflection); ``go_silent`` stops the device or transport delivering input. None: not applicable."""

    driver: Driver
    connect: Callable[[], None]
    start_motion: Callable[[], None] | None = None
    go_silent: Callable[[], None] | None = None
    close: Callable[[], None] = field(default=lambda: None)


RigFactory = Callable[[DriverContext], Rig]


def _plain(ctx: DriverContext, name: str) -> Rig:
    driver = get_driver_plugin(name).make(ctx)
    return Rig(driver, driver.connect)


def _scripted(ctx: DriverContext) -> Rig:
    rig = _plain(ctx, "scripted")
    rig.start_motion = lambda: None  # it moves toward its first waypoint whenever it sees the arm
    return rig


def _keyboard(ctx: DriverContext) -> Rig:
    import pygame

    rig = _plain(ctx, "keyboard")

    def press() -> None:
        for key in (pygame.K_SPACE, pygame.K_w):
            pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=key, mod=0))

    rig.start_motion = press
    return rig


def _gamepad(ctx: DriverContext) -> Rig:
    from tests.sdl_virtual import VirtualPad

    pad = VirtualPad().attach()
    driver = get_driver_plugin("gamepad").make(ctx)

    def start() -> None:
        pad.set_button("leftshoulder", False)
        driver.poll(time.monotonic(), None)
        pad.set_button("leftshoulder", True)
        pad.set_axis("righty", -1.0)

    return Rig(driver, driver.connect, start, pad.detach, pad.detach)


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


def _spacemouse(ctx: DriverContext) -> Rig:
    from drivers.spacemouse import SpaceMouseDriver

    hid = StreamingHid()
    config = get_driver_plugin("spacemouse").make(ctx).config
    driver = SpaceMouseDriver(config, opener=lambda: (hid, "SpaceNavigator (replayed HID stream)"))

    def start() -> None:
        hid.pending.append(bytes.fromhex("030100"))  # left button: dead-man
        hid.counts = (0, -350, 0, 0, 0, 0)  # pushed away from the user

    def silence() -> None:
        hid.counts = None  # the device stops reporting while the last state is off centre

    return Rig(driver, driver.connect, start, silence)


def _master_arm(ctx: DriverContext) -> Rig:
    from tests.device_rigs import MasterArmLink

    link = MasterArmLink()
    driver = link.driver()
    return Rig(driver, lambda: link.connect(driver), lambda: link.arm(driver), lambda: None, link.close)


def _phone(ctx: DriverContext) -> Rig:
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

    return Rig(driver, connect, start, lambda: None, close)


def _replay(ctx: DriverContext) -> Rig:
    import json
    import tempfile

    from app.core.command_log import FORMAT, VERSION, read_log
    from drivers.replay import ReplayDriver

    path = Path(tempfile.mkdtemp()) / "session.commands.jsonl"
    lines = [{"format": FORMAT, "version": VERSION, "stale_after_s": 0.25, "joints": len(ctx.joint_names)}]
    lines += [{"t": 0.01 * k, "c": {"ts": 0.01 * k, "enable": True, "twist": [0.5, 0, 0, 0, 0, 0]}} for k in range(100)]
    path.write_text("\n".join(json.dumps(x) for x in lines) + "\n")
    driver = ReplayDriver(read_log(path), len(ctx.joint_names))
    return Rig(driver, driver.connect)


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


# -- the checker ------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def arm() -> tuple[DriverContext, Observation]:
    robot = RobotModel(ROOT / "urdf" / "hmm_arm.urdf", "tool")
    home = robot.fk(robot.home)
    ctx = DriverContext(tuple(robot.joint_names), robot.lower, robot.upper, robot.home,
                        tuple(EmptyWorld().plan(home)))
    obs = Observation(time_s=0.0, q=robot.home.copy(), qd=np.zeros(robot.n), tool_position=home.position,
                      tool_rotation=home.rotation)
    return ctx, obs


def _skip_if_unwritten(exc: ModuleNotFoundError) -> None:
    if exc.name and exc.name.startswith(("drivers.", "tests.")):
        pytest.skip(f"module not written yet ({exc.name})")
    raise exc


def _module(name: str) -> object:
    try:
        module = importlib.import_module(DRIVER_MODULES[name])
    except ModuleNotFoundError as exc:
        _skip_if_unwritten(exc)
    if not hasattr(module, "PLUGIN"):
        pytest.skip(f"module not written yet ({DRIVER_MODULES[name]} has no PLUGIN)")
    return module


@pytest.fixture
def rig(request: pytest.FixtureRequest, arm: tuple[DriverContext, Observation]) -> Iterator[Rig]:
    name = request.param
    _module(name)
    try:
        made = RIGS.get(name, lambda ctx: _plain(ctx, name))(arm[0])
    except ModuleNotFoundError as exc:
        _skip_if_unwritten(exc)
    yield made
    made.driver.disconnect()
    made.close()


def _connect(rig: Rig) -> None:
    try:
        rig.connect()
    except HmmError as exc:
        pytest.fail(f"{rig.driver.name}: connect failed ({exc}); if it needs hardware or a transport, add a rig "
                    "factory for it to RIGS in tests/test_driver_conformance.py")


def _moves(cmd: OperatorCommand) -> bool:
    return cmd.enable and (cmd.mode is Mode.JOINT_POSITION or any(cmd.twist) or any(cmd.jog or ()))


class LoopView:
    """Polls like the loop does and applies its rule: keep the newest command until it is stale."""

    def __init__(self, rig: Rig, obs: Observation) -> None:
        self.driver, self.obs = rig.driver, obs
        self.last: OperatorCommand | None = None

    def poll(self) -> bool:
        """Poll once; True if the command the loop would use now moves the arm."""
        now = time.monotonic()
        cmd = self.driver.poll(now, self.obs)
        if cmd is not None:
            assert isinstance(cmd, OperatorCommand), f"poll returned {type(cmd).__name__}"
            assert cmd.timestamp_s <= now + 1e-9, "a command is stamped later than the loop clock it was read on"
            self.last = cmd
        stale = self.last is None or now - self.last.timestamp_s > self.driver.stale_after_s
        return not stale and _moves(self.last)

    def poll_until_motion(self) -> bool:
        deadline = time.monotonic() + MOTION_WAIT_S
        while time.monotonic() < deadline:
            if self.poll():
                return True
            time.sleep(0.001)
        return False


NAMES = list(DRIVER_MODULES)


@pytest.mark.parametrize("name", NAMES)
def test_module_does_not_import_pybullet(name: str) -> None:
    _module(name)
    code = (f"import importlib, sys; importlib.import_module({DRIVER_MODULES[name]!r}).PLUGIN; "
            "print(','.join(m for m in ('pybullet', 'pybullet_data', 'app.robot.physics') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "", f"{DRIVER_MODULES[name]} imports {out.stdout.strip()}"


@pytest.mark.parametrize("rig", NAMES, indirect=True)
def test_lifecycle_twice(rig: Rig, arm: tuple[DriverContext, Observation]) -> None:
    view = LoopView(rig, arm[1])
    for _ in range(2):
        _connect(rig)
        assert isinstance(rig.driver.health, Health)
        for _ in range(5):
            view.poll()
        rig.driver.disconnect()
        rig.driver.disconnect()
        assert rig.driver.health.state is HealthState.DISCONNECTED


@pytest.mark.parametrize("rig", NAMES, indirect=True)
def test_poll_never_blocks(rig: Rig, arm: tuple[DriverContext, Observation]) -> None:
    _connect(rig)
    view = LoopView(rig, arm[1])
    view.poll()
    if rig.start_motion is not None:
        rig.start_motion()
    durations = []
    for _ in range(200):
        t0 = time.perf_counter()
        view.poll()
        durations.append(time.perf_counter() - t0)
    assert statistics.median(durations) < POLL_BUDGET_S, f"median poll {statistics.median(durations) * 1e3:.3f} ms"
    assert max(durations) < POLL_MAX_S, f"slowest poll {max(durations) * 1e3:.1f} ms"


@pytest.mark.parametrize("rig", NAMES, indirect=True)
def test_stale_input_yields_no_motion(rig: Rig, arm: tuple[DriverContext, Observation]) -> None:
    if rig.start_motion is None or rig.go_silent is None:
        pytest.skip(f"{rig.driver.name} reads its input afresh every poll; its input cannot go stale")
    _connect(rig)
    view = LoopView(rig, arm[1])
    view.poll()
    rig.start_motion()
    assert view.poll_until_motion(), "the rig asked for motion but the driver never commanded any"
    rig.go_silent()
    t_silent = time.monotonic()
    while time.monotonic() < t_silent + rig.driver.stale_after_s + 0.02:
        view.poll()
        time.sleep(0.002)
    assert not any(view.poll() for _ in range(5)), "input went silent but motion is still commanded"


def test_spacemouse_without_a_device_fails_at_connect_with_a_clear_message(arm) -> None:
    hid = pytest.importorskip("hid")
    from drivers.spacemouse import PLUGIN, PRODUCTS

    if any((d["vendor_id"], d["product_id"]) in PRODUCTS for d in hid.enumerate()):
        pytest.skip("a SpaceMouse is plugged in")
    driver = PLUGIN.make(arm[0])
    with pytest.raises(DriverError, match=r"no 3Dconnexion SpaceMouse found.*plug it in"):
        driver.connect()

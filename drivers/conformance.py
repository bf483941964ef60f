"""Conformance checks for the Driver contract (drivers/base.py), as library functions (like Gymnasium's
``check_env``). Run them on your own driver, in your CI, after it is constructed::

    from drivers.conformance import DriverRig, check_driver
    check_driver(MyDriver(...))                      # lifecycle, poll timing, the optional abilities
    check_driver(DriverRig(driver, start_motion=press_deadman_and_push, go_silent=unplug))  # + stale input
    check_driver("gamepad")                          # a registered name: its module is checked too

Each check raises :class:`~app.core.errors.ConformanceError` (an ``AssertionError`` too, so test runners show it
as a failure) saying what broke; :func:`check_driver` runs them all and returns the checks it had to skip.

- :func:`check_module`: the module imports in a fresh interpreter, defines ``PLUGIN`` (a ``DriverPlugin``) and
  loads nothing of the simulator or of the layers above drivers (pybullet, the loop, the recorder, ...);
- :func:`check_lifecycle`: connect / poll / disconnect / disconnect, twice; every command is an OperatorCommand
  stamped no later than the loop clock; health is a Health, DISCONNECTED after disconnecting;
- :func:`check_poll_timing`: ``poll`` never blocks: median under ``budget_s`` over 200 polls with live input, no
  single poll over ``max_s`` (above scheduler jitter on a loaded machine, below any read timeout);
- :func:`check_stale_input`: with motion asked for, the input goes silent, and ``stale_after_s`` later the command
  the loop would use (its staleness rule) moves nothing (needs a rig that can ask for motion and go silent);
- :func:`check_abilities`: ``finished`` and ``estopped`` are bools, ``raw_state()`` maps names to numbers (NaN: not
  read yet), ``counters()`` names to counts >= 0, ``send_feedback`` takes every kind of Feedback without blocking
  and ``feedback_state()`` then maps names to numbers, ``console_keys`` are pygame key names and
  ``on_console_keys`` takes them, a ConsoleAttachable driver draws into a surface.
"""

from __future__ import annotations

import math
import os
import statistics
import subprocess
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from app.core.command import Gripper, Mode, OperatorCommand
from app.core.config import DEFAULT_URDF
from app.core.errors import ConformanceError, HmmError
from app.core.feedback import Feedback, LightState
from app.core.observation import Observation, Waypoint
from app.robot.robot_model import RobotModel
from drivers import DRIVER_MODULES, get_driver_plugin
from drivers.base import ConsoleAttachable, Driver, DriverContext, DriverPlugin, Health, HealthState

ROOT = Path(__file__).resolve().parent.parent
POLL_BUDGET_S = 1e-3  # median poll time [s]
POLL_MAX_S = 0.5  # worst single poll [s]: a poll that waits for input blocks for a read timeout
MOTION_WAIT_S = 1.0  # how long [s] the input may take to produce motion
FORBIDDEN = ("pybullet", "pybullet_data", "app.robot.physics", "app.control", "app.actuation", "app.recording",
             "app.session", "app.operator", "app.tools", "app.cli", "worlds")  # what a driver module must not load


@dataclass
class DriverRig:
    """A driver on its transport. ``connect`` opens it (default ``driver.connect``); ``start_motion`` makes the
    input ask for motion (dead-man held and a deflection); ``go_silent`` stops the device or transport
    delivering input; ``close`` releases the transport. None: not applicable."""

    driver: Driver
    connect: Callable[[], None] | None = None
    start_motion: Callable[[], None] | None = None
    go_silent: Callable[[], None] | None = None
    close: Callable[[], None] = field(default=lambda: None)

    def open(self) -> None:
        """Connect the driver (through the rig's transport)."""
        try:
            (self.connect or self.driver.connect)()
        except HmmError as exc:
            raise ConformanceError(f"{self.driver.name}: connect failed ({exc}); if it needs hardware or a "
                                   "transport, pass a DriverRig whose connect provides it") from exc


def default_context(urdf: Path = DEFAULT_URDF, tool_link: str = "tool") -> tuple[DriverContext, Observation]:
    """A DriverContext for the arm in ``urdf`` (a two-waypoint plan 10 cm from the tool's home position and back)
    and the Observation of that arm at rest at home."""
    robot = RobotModel(urdf, tool_link)
    home = robot.fk(robot.home)
    plan = (Waypoint(home.position + np.array([0.1, 0.0, 0.0]), label="out"),
            Waypoint(home.position.copy(), gripper=Gripper.CLOSE, label="back"))
    ctx = DriverContext(tuple(robot.joint_names), robot.lower, robot.upper, robot.home, plan)
    obs = Observation(time_s=0.0, q=robot.home.copy(), qd=np.zeros(robot.n), tool_position=home.position,
                      tool_rotation=home.rotation)
    return ctx, obs


def check_module(module: str) -> None:
    """``module`` imports in a fresh interpreter, defines a DriverPlugin ``PLUGIN`` and loads none of FORBIDDEN."""
    code = (f"import importlib, sys; from drivers.base import DriverPlugin; m = importlib.import_module({module!r}); "
            "assert isinstance(getattr(m, 'PLUGIN', None), DriverPlugin), 'no PLUGIN = DriverPlugin(...)'; "
            f"print(','.join(n for n in sys.modules if n.startswith({FORBIDDEN!r})))")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), *(p for p in sys.path if p)])}
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120, env=env)
    if out.returncode != 0:
        raise ConformanceError(f"{module} does not import cleanly: {out.stderr.strip()[-1500:]}")
    loaded = out.stdout.strip()
    if loaded:
        raise ConformanceError(f"{module} imports {loaded}; a driver may import only app.core and app.robot "
                               "(it never touches the simulator)")


class LoopView:
    """Polls like the loop does and applies its rule: keep the newest command until it is stale."""

    def __init__(self, driver: Driver, obs: Observation) -> None:
        self.driver, self.obs = driver, obs
        self.last: OperatorCommand | None = None

    def poll(self) -> bool:
        """Poll once; True if the command the loop would use now moves the arm."""
        now = time.monotonic()
        cmd = self.driver.poll(now, self.obs)
        if cmd is not None:
            if not isinstance(cmd, OperatorCommand):
                raise ConformanceError(f"{self.driver.name}: poll returned {type(cmd).__name__}, not OperatorCommand")
            if cmd.timestamp_s > now + 1e-9:
                raise ConformanceError(f"{self.driver.name}: a command is stamped later than the loop clock it was "
                                       "read on; stamp it with the now_s poll was given (or earlier)")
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


def _moves(cmd: OperatorCommand) -> bool:
    return cmd.enable and (cmd.mode is Mode.JOINT_POSITION or any(cmd.twist) or any(cmd.jog or ()))


def check_lifecycle(rig: DriverRig, obs: Observation) -> None:
    """Connect, poll, disconnect twice, and all of that twice (module docstring)."""
    driver, view = rig.driver, LoopView(rig.driver, obs)
    for _ in range(2):
        rig.open()
        if not isinstance(driver.health, Health):
            raise ConformanceError(f"{driver.name}: health is {type(driver.health).__name__}, not Health")
        for _ in range(5):
            view.poll()
        driver.disconnect()
        driver.disconnect()
        if driver.health.state is not HealthState.DISCONNECTED:
            raise ConformanceError(f"{driver.name}: health is {driver.health.state.value} after disconnect(); "
                                   "report HealthState.DISCONNECTED")


def check_poll_timing(rig: DriverRig, obs: Observation, budget_s: float = POLL_BUDGET_S,
                      max_s: float = POLL_MAX_S) -> None:
    """``poll`` never blocks: median under ``budget_s`` [s], every poll under ``max_s`` [s] (module docstring)."""
    rig.open()
    view = LoopView(rig.driver, obs)
    view.poll()
    if rig.start_motion is not None:
        rig.start_motion()
    durations = []
    for _ in range(200):
        t0 = time.perf_counter()
        view.poll()
        durations.append(time.perf_counter() - t0)
    median = statistics.median(durations)
    if median >= budget_s:
        raise ConformanceError(f"{rig.driver.name}: median poll {median * 1e3:.3f} ms >= {budget_s * 1e3:g} ms; "
                               "poll must return at once (read input in a thread or non-blocking)")
    if max(durations) >= max_s:
        raise ConformanceError(f"{rig.driver.name}: slowest poll {max(durations) * 1e3:.1f} ms; poll must never "
                               "wait for input")


def check_stale_input(rig: DriverRig, obs: Observation) -> bool:
    """Silent input yields no motion after ``stale_after_s``; False (skipped) for a rig that cannot ask for motion
    and then go silent (a driver that reads its input afresh every poll)."""
    if rig.start_motion is None or rig.go_silent is None:
        return False
    rig.open()
    view = LoopView(rig.driver, obs)
    view.poll()
    rig.start_motion()
    if not view.poll_until_motion():
        raise ConformanceError(f"{rig.driver.name}: the rig asked for motion but the driver never commanded any")
    rig.go_silent()
    t_silent = time.monotonic()
    while time.monotonic() < t_silent + rig.driver.stale_after_s + 0.02:
        view.poll()
        time.sleep(0.002)
    if any(view.poll() for _ in range(5)):
        raise ConformanceError(f"{rig.driver.name}: input went silent but motion is still commanded after "
                               f"stale_after_s = {rig.driver.stale_after_s} s; stamp commands with the time the "
                               "input was read, not the time of the poll")
    return True


def feedback_kinds(n: int) -> tuple[Feedback, ...]:
    """One Feedback of each kind a driver of an ``n``-joint arm may be sent: idle; a limiter acting while in
    contact (with its wrench and the tool Jacobian) and holding; e-stop with both lights red and a non-finite joint
    state."""
    near = tuple(0.3 - 0.1 * i for i in range(n))  # [rad], the last ones past their limit
    wrench = (0.0, 0.0, -150.0, 5.0, 0.0, 0.0)  # [N, N m]
    jacobian = tuple(tuple(0.5 if (r + c) % 3 == 0 else 0.0 for c in range(n)) for r in range(6))
    return (
        Feedback(0.0, limit_distance_rad=(1.0,) * n),
        Feedback(0.01, LightState("actuated", "orange", (255, 140, 0)), LightState("active", "amber", (255, 191, 0)),
                 "position", 0.4, near, True, Gripper.CLOSE, True, contact_wrench_world=wrench,
                 contact_wrench_tool=wrench, tool_jacobian=jacobian, gripper_force_n=80.0),
        Feedback(0.02, LightState("fault", "red", (230, 30, 30), "e-stop latched"),
                 LightState("error", "red", (230, 30, 30), "e-stop"), "singularity", 1.0, (float("nan"),) * n,
                 False, Gripper.OPEN, False, True, True),
    )


def _key_names(keys: Sequence[str], name: str) -> None:
    if not isinstance(keys, tuple) or not all(isinstance(k, str) and k for k in keys):
        raise ConformanceError(f"{name}: console_keys must be a tuple of pygame key names, got {keys!r}")
    if keys:
        import pygame

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # key_code warns before pygame.init(); the names are right either way
            for key in keys:
                try:
                    pygame.key.key_code(key)
                except ValueError:
                    raise ConformanceError(f"{name}: console key {key!r} is no pygame key name "
                                           "(e.g. 'space', 'up', 'w', 'return')") from None


def check_abilities(rig: DriverRig, obs: Observation) -> None:
    """The optional members of the contract, connected and polled (module docstring)."""
    driver, name = rig.driver, rig.driver.name
    rig.open()
    view = LoopView(driver, obs)
    for feedback in feedback_kinds(len(obs.q)):
        view.poll()
        for attr in ("finished", "estopped"):
            if not isinstance(getattr(driver, attr), (bool, np.bool_)):
                raise ConformanceError(f"{name}: {attr} must be a bool, got {getattr(driver, attr)!r}")
        raw = driver.raw_state()
        if not isinstance(raw, dict) or not all(isinstance(k, str) and _number(v) for k, v in raw.items()):
            raise ConformanceError(f"{name}: raw_state() must map names to numbers (NaN for not read yet, never "
                                   f"inf), got {raw!r}")
        counts = driver.counters()
        if not isinstance(counts, dict) or not all(isinstance(k, str) and isinstance(v, (int, np.integer)) and v >= 0
                                                   for k, v in counts.items()):
            raise ConformanceError(f"{name}: counters() must map names to counts >= 0, got {counts!r}")
        t0 = time.perf_counter()
        driver.send_feedback(feedback)
        if time.perf_counter() - t0 >= POLL_MAX_S:
            raise ConformanceError(f"{name}: send_feedback blocked; it runs inside the control tick")
        sent = driver.feedback_state()
        if not isinstance(sent, dict) or not all(isinstance(k, str) and _number(v) for k, v in sent.items()):
            raise ConformanceError(f"{name}: feedback_state() must map names to numbers, got {sent!r}")
    _key_names(driver.console_keys, name)
    for pressed in (frozenset(driver.console_keys), frozenset()):
        driver.on_console_keys(pressed)
        view.poll()
    if isinstance(driver, ConsoleAttachable):
        import pygame

        driver.attach_surface(pygame.Surface((640, 120)))
        view.poll()


def _number(value: object) -> bool:
    try:
        return not math.isinf(float(value))
    except (TypeError, ValueError):
        return False


def _rig(target: Driver | DriverRig | DriverPlugin | str, ctx: DriverContext) -> DriverRig:
    if isinstance(target, DriverRig):
        return target
    if isinstance(target, str):
        if target in DRIVER_MODULES:
            check_module(DRIVER_MODULES[target])
        target = get_driver_plugin(target)
    if isinstance(target, DriverPlugin):
        target = target.make(ctx)
    if not isinstance(target, Driver):
        raise ConformanceError(f"check_driver needs a Driver, a DriverRig, a DriverPlugin or a registered name, got "
                               f"{type(target).__name__}")
    return DriverRig(target)


def check_driver(target: Driver | DriverRig | DriverPlugin | str, context: DriverContext | None = None,
                 observation: Observation | None = None) -> list[str]:
    """Run every check on ``target`` (module docstring); ``context`` and ``observation`` default to
    :func:`default_context`. Returns the names of the checks skipped; raises ConformanceError on the first
    broken rule. The driver is disconnected and the rig closed afterwards."""
    if context is None or observation is None:
        default_ctx, default_obs = default_context()
        context, observation = context or default_ctx, observation or default_obs
    rig = _rig(target, context)
    skipped = []
    try:
        for check in (check_lifecycle, check_poll_timing, check_abilities):
            check(rig, observation)
            rig.driver.disconnect()
        if not check_stale_input(rig, observation):
            skipped.append("stale_input")
    finally:
        rig.driver.disconnect()
        rig.close()
    return skipped

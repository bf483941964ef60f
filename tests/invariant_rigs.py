"""Every driver on its real transport, fed one operator input per control tick, for the invariant suite
(tests/test_invariants.py): UDP on 127.0.0.1 (phone), a pty with the emulator's frames (master arm), an SDL
virtual pad (gamepad), posted pygame key events (keyboard), a replayed HID report stream (SpaceMouse), a
command-log file (replay), and the scripted operator's own plan.

An :class:`Input` is what a person does at one tick: dead-man held or not, a normalised stick deflection
(6,) and, for the master arm, its joint angles [rad] (7,). :class:`RandomOperator` makes a seeded random walk
of them; :meth:`InputRig.feed` puts one on the transport before the tick polls it, :meth:`InputRig.garbage`
puts bytes the driver must reject (where the transport carries bytes).
"""

from __future__ import annotations

import json
import os
import socket
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from app.core.command_log import FORMAT, VERSION, read_log
from app.core.config import SessionConfig
from app.core.observation import Waypoint
from app.session.hooks import SessionHook
from app.session.loop import Session
from drivers.base import Driver

COUNT_RAD = 2 * np.pi / 1024  # one count of the arm's 10-bit joint encoders [rad]
AXIS_KEYS = (("d", "a"), ("w", "s"), ("r", "f"), ("i", "k"), ("o", "u"), ("l", "j"))  # keyboard (+, -) per axis


@dataclass(frozen=True)
class Input:
    """One tick of operator input: dead-man, stick (6,) in [-1, 1], master-arm joint angles [rad] (7,)."""

    deadman: bool
    stick: np.ndarray
    master_rad: np.ndarray


class RandomOperator:
    """A seeded random walk of operator input: the stick wanders (steps of ``step`` per tick, clipped to
    [-1, 1]), the dead-man is held and released for stretches of 0.3-1.2 s (``enabled=False``: never held)."""

    def __init__(self, seed: int, dt_s: float, enabled: bool = True, step: float = 0.08,
                 master_limit_rad: float = 0.6) -> None:
        self.rng, self.dt_s, self.enabled, self.step = np.random.default_rng(seed), dt_s, enabled, step
        self.master_limit_rad = master_limit_rad
        self.stick, self.master = np.zeros(6), np.zeros(7)
        self.deadman, self._switch_s, self.t_s = False, 0.3, 0.0

    def next(self) -> Input:
        """The input of the next tick."""
        rng = self.rng
        self.t_s += self.dt_s
        if self.t_s >= self._switch_s:
            self.deadman = self.enabled and not self.deadman
            self._switch_s = self.t_s + rng.uniform(0.3, 1.2)
        self.stick = np.clip(self.stick + rng.normal(0.0, self.step, 6), -1.0, 1.0)
        self.master = np.clip(self.master + rng.normal(0.0, 0.01, 7), -self.master_limit_rad, self.master_limit_rad)
        return Input(self.deadman, self.stick.copy(), self.master.copy())


class InputRig:
    """A driver on its transport. ``session(cfg)`` builds and connects the Session; ``feed`` and ``garbage``
    act on the transport before a tick; ``close`` releases it."""

    name = ""
    garbage_ok = False  # the transport carries bytes the driver must reject

    def __init__(self, driver: Driver) -> None:
        self.driver = driver

    def session(self, cfg: SessionConfig, hooks: list[SessionHook]) -> Session:
        return Session(cfg, driver=self.driver, hooks=hooks)

    def feed(self, inp: Input) -> None:
        """Put ``inp`` on the transport."""

    def garbage(self, rng: np.random.Generator) -> None:
        """Put bytes on the transport that are no valid input."""

    def close(self) -> None:
        """Release the transport."""


class ScriptedRig(InputRig):
    """The scripted operator: its world's plan (random input: the plan), or one waypoint at home dwelt on
    (rest: it has arrived and holds the dead-man released)."""

    name = "scripted"

    def __init__(self, rest: bool) -> None:
        self.rest = rest
        super().__init__(None)  # type: ignore[arg-type]

    def session(self, cfg: SessionConfig, hooks: list[SessionHook]) -> Session:
        if not self.rest:
            session = Session(cfg, hooks=hooks)
        else:
            from app.robot.robot_model import RobotModel
            from drivers.scripted.driver import ScriptedDriver

            robot = RobotModel(cfg.urdf, cfg.tool_link)
            home = robot.fk(robot.home)
            session = Session(cfg, driver=ScriptedDriver([Waypoint(home.position, dwell_s=1e6)]), hooks=hooks)
        self.driver = session.device
        return session


class ReplayRig(InputRig):
    """A command log written from the operator's inputs ahead of the run, replayed on the loop clock."""

    name = "replay"

    def __init__(self, inputs: list[Input], dt_s: float, speed_scale: float = 0.5) -> None:
        from drivers.replay import ReplayDriver

        self.folder = tempfile.TemporaryDirectory()
        path = Path(self.folder.name) / "operator.commands.jsonl"
        lines = [{"format": FORMAT, "version": VERSION, "stale_after_s": 0.25, "joints": 7}]
        lines += [{"t": k * dt_s, "c": {"ts": k * dt_s, "enable": inp.deadman, "twist": inp.stick.tolist(),
                                         "speed_scale": speed_scale}} for k, inp in enumerate(inputs)]
        path.write_text("\n".join(json.dumps(x) for x in lines) + "\n")
        super().__init__(ReplayDriver(read_log(path), 7))

    def close(self) -> None:
        self.folder.cleanup()


class PhoneRig(InputRig):
    """Project-format packets over UDP on 127.0.0.1: the stick's x is the roll, y the pitch (the arrows
    follow where the phone points), the forward arrow held while the stick's y is positive."""

    name = "phone"
    garbage_ok = True

    def __init__(self) -> None:
        from drivers.phone.driver import PhoneDriver

        super().__init__(PhoneDriver(bind="127.0.0.1", port=0))
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.seq = 0

    def feed(self, inp: Input) -> None:
        from drivers.phone.emulator import datagrams
        from drivers.phone.packets import PhoneButtons
        from drivers.phone.scripts import PhonePose

        self.seq += 1
        s = inp.stick
        pose = PhonePose(azimuth=0.5 * s[5], pitch=0.6 * s[1], roll=0.6 * s[0],
                         buttons=PhoneButtons(forward=bool(s[2] > 0.2), backward=bool(s[2] < -0.2),
                                              orientation=bool(s[3] > 0.5), actuate=inp.deadman))
        for data in datagrams(pose, "project", self.seq, time.monotonic(), None):
            self.sock.sendto(data, ("127.0.0.1", self.driver.address[1]))

    def garbage(self, rng: np.random.Generator) -> None:
        self.sock.sendto(rng.bytes(int(rng.integers(1, 300))), ("127.0.0.1", self.driver.address[1]))

    def close(self) -> None:
        self.sock.close()


class MasterArmRig(InputRig):
    """Emulator frames on a pty: the master's joint angles and the actuation button (the dead-man)."""

    name = "master_arm"
    garbage_ok = True

    def __init__(self) -> None:
        from tests.device_rigs import MasterArmLink

        self.link = MasterArmLink(noise_counts=1)
        super().__init__(None)  # type: ignore[arg-type]

    def session(self, cfg: SessionConfig, hooks: list[SessionHook]) -> Session:
        from app.robot.robot_model import RobotModel
        from drivers.master_arm.driver import MasterArmDriver
        from drivers.master_arm.emulator import Streamer

        robot = RobotModel(cfg.urdf, cfg.tool_link)
        self.driver = MasterArmDriver(tuple(robot.joint_names), robot.lower, robot.upper, robot.home,
                                      port=self.link.port.name)
        streamer = Streamer(self.link.emulator, self.link.port).start()  # frames while it calibrates
        try:
            return Session(cfg, driver=self.driver, hooks=hooks)
        finally:
            streamer.stop()
            self.link.t_s = max(self.link.t_s, streamer.elapsed_s)
            self.link.sync_clock()

    def feed(self, inp: Input) -> None:
        from drivers.master_arm.protocol import BUTTON_ACTUATE

        self.link.write_frame(inp.master_rad, BUTTON_ACTUATE if inp.deadman else 0)

    def garbage(self, rng: np.random.Generator) -> None:
        self.link.port.write(rng.bytes(int(rng.integers(1, 64))))

    def close(self) -> None:
        self.link.close()


class GamepadRig(InputRig):
    """An SDL virtual game controller with the Mk II mapping (LB: dead-man)."""

    name = "gamepad"

    def __init__(self) -> None:
        from drivers.gamepad import load_mapping
        from drivers.gamepad.driver import GamepadDriver
        from tests.device_rigs import HMM_JOINTS
        from tests.sdl_virtual import VirtualPad

        self.pad = VirtualPad().attach()
        super().__init__(GamepadDriver(load_mapping("mk2"), HMM_JOINTS))

    def feed(self, inp: Input) -> None:
        s, pad = inp.stick, self.pad
        for axis, value in (("rightx", s[0]), ("righty", -s[1]), ("lefty", s[3]), ("leftx", -s[5]),
                            ("righttrigger", max(s[2], 0.0)), ("lefttrigger", max(-s[2], 0.0))):
            pad.set_axis(axis, float(value))
        pad.set_button("leftshoulder", inp.deadman)

    def close(self) -> None:
        self.pad.detach()


class KeyboardRig(InputRig):
    """pygame key events: an axis key held while the stick's axis is past half, SPACE for the dead-man."""

    name = "keyboard"

    def __init__(self) -> None:
        from drivers.keyboard import KeyboardDriver

        super().__init__(KeyboardDriver())
        self.held: set[str] = set()

    def feed(self, inp: Input) -> None:
        import pygame

        want = {"space"} if inp.deadman else set()
        for (plus, minus), value in zip(AXIS_KEYS, inp.stick, strict=True):
            if value > 0.5:
                want.add(plus)
            elif value < -0.5:
                want.add(minus)
        for name, kind in [(k, pygame.KEYUP) for k in self.held - want] + [(k, pygame.KEYDOWN)
                                                                           for k in want - self.held]:
            pygame.event.post(pygame.event.Event(kind, key=pygame.key.key_code(name), mod=0))
        self.held = want


class HidStream:
    """A SpaceMouse's HID reports as the device sends them: the buttons on a change, reports 1 and 2 while
    the cap is off centre (one centred report when it returns)."""

    def __init__(self) -> None:
        self.pending: list[bytes] = []
        self.counts = (0,) * 6
        self.buttons = 0

    def set(self, counts: tuple[int, ...], buttons: int) -> None:
        if buttons != self.buttons:
            self.pending.append(bytes([3]) + buttons.to_bytes(2, "little"))
            self.buttons = buttons
        if any(counts) or any(self.counts):
            body = b"".join(int(c).to_bytes(2, "little", signed=True) for c in counts)
            self.pending += [b"\x01" + body[:6], b"\x02" + body[6:]]
        self.counts = counts

    def read(self, max_length: int) -> list[int]:
        return list(self.pending.pop(0)) if self.pending else []

    def close(self) -> None:
        self.pending.clear()


class SpaceMouseRig(InputRig):
    """A replayed HID stream (the hidapi boundary): the cap's counts and the left button (dead-man)."""

    name = "spacemouse"

    def __init__(self) -> None:
        from drivers.spacemouse import SpaceMouseConfig, SpaceMouseDriver

        self.hid = HidStream()
        self.config = SpaceMouseConfig()
        super().__init__(SpaceMouseDriver(self.config, opener=lambda: (self.hid, "SpaceNavigator (replayed)")))

    def feed(self, inp: Input) -> None:
        counts = tuple(round(float(v) * self.config.full_scale) for v in inp.stick)
        self.hid.set(counts, int(inp.deadman))


def make_rig(name: str, inputs: list[Input], dt_s: float, rest: bool) -> InputRig:
    """The rig of driver ``name``; a replay rig plays ``inputs``, the scripted one its plan (or rests)."""
    if name == "replay":
        return ReplayRig(inputs, dt_s)
    if name == "scripted":
        return ScriptedRig(rest)
    return {"phone": PhoneRig, "master_arm": MasterArmRig, "gamepad": GamepadRig, "keyboard": KeyboardRig,
            "spacemouse": SpaceMouseRig}[name]()


class Invariants(SessionHook):
    """Checks every tick: no joint faster than its URDF speed limit (measured), and with no enabled command
    no joint more than one encoder count from where it was ``settle_s`` after the command stopped (a moving
    arm needs that long to brake). :attr:`violation` is the first broken rule (None: none yet)."""

    def __init__(self, velocity_limit: np.ndarray, settle_s: float, count_rad: float = COUNT_RAD) -> None:
        self.inv_limit, self.settle_s, self.count_rad = 1.0 / np.asarray(velocity_limit), settle_s, count_rad
        self.violation: str | None = None
        self.peak_speed_ratio = 0.0
        self.peak_drift_counts = 0.0
        self.enabled_ticks = 0
        self._stopped_s: float | None = None
        self._anchor: np.ndarray | None = None

    def after_tick(self, ctx) -> None:
        kin, t = ctx.kinematics, ctx.time_s
        ratio = float(np.max(np.abs(kin.qd_true) * self.inv_limit))
        self.peak_speed_ratio = max(self.peak_speed_ratio, ratio)
        if ratio > 1.0 + 1e-6 and self.violation is None:
            joint = int(np.argmax(np.abs(kin.qd_true) * self.inv_limit))
            self.violation = f"t={t:.2f} s: joint {joint} at {100 * ratio:.1f} % of its speed limit"
        if ctx.command.enable:
            self.enabled_ticks += 1
            self._stopped_s, self._anchor = None, None
            return
        if self._stopped_s is None:
            self._stopped_s = t - ctx.dt_s
        if self._anchor is None:
            if t - self._stopped_s >= self.settle_s - 1e-9:
                self._anchor = kin.q_true.copy()
            return
        drift = float(np.max(np.abs(kin.q_true - self._anchor))) / self.count_rad
        self.peak_drift_counts = max(self.peak_drift_counts, drift)
        if drift > 1.0 and self.violation is None:
            joint = int(np.argmax(np.abs(kin.q_true - self._anchor)))
            self.violation = (f"t={t:.2f} s: joint {joint} moved {drift:.2f} encoder counts with no enabled "
                              f"command (since t={self._stopped_s + self.settle_s:.2f} s)")


def run(rig: InputRig, cfg: SessionConfig, inputs: Iterator[Input] | None, settle_s: float,
        garbage_every: int = 0, seed: int = 0) -> Invariants:
    """Run ``cfg.duration_s`` of ticks, feeding one input per tick (None: the device stays silent) and garbage
    every ``garbage_every``-th tick where the transport carries bytes; stops at the first violation."""
    from app.robot.robot_model import RobotModel

    check = Invariants(RobotModel(cfg.urdf, cfg.tool_link).velocity_limit, settle_s)
    rng = np.random.default_rng(seed)
    try:
        with rig.session(cfg, [check]) as session:
            for tick in range(round(cfg.duration_s * cfg.loop_hz)):
                if inputs is not None:
                    rig.feed(next(inputs))
                if garbage_every and rig.garbage_ok and tick % garbage_every == 0:
                    rig.garbage(rng)
                _settle_transport(rig)
                session.tick()
                if check.violation is not None:
                    break
    finally:
        rig.close()
    return check


def _settle_transport(rig: InputRig) -> None:
    """Let what was just written reach the driver's end (bounded)."""
    if isinstance(rig, MasterArmRig):
        rig.link.port.wait_readable(1.0)
    elif isinstance(rig, PhoneRig):
        os.sched_yield()

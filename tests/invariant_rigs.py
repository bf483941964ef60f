"""Every driver on its real transport, fed one operator input per control tick, for the invariant suite
(tests/test_invariants.py): UDP on 127.0.0.1 (phone), a pty with the emulator's frames (master arm), an SDL
virtual pad (gamepad), posted pygame key events (keyboard), a replayed HID report stream (SpaceMouse), a
command-log file (replay), and the scripted operator's own plan.

An :class:`~tests.invariant_checks.Input` is what a person does at one tick (tests/invariant_checks.py);
:meth:`InputRig.feed` puts one on the transport before the tick polls it, :meth:`InputRig.garbage` puts bytes
the driver must reject (where the transport carries bytes).
"""

from __future__ import annotations

import json
import os
import socket
import tempfile
import time
from pathlib import Path

import numpy as np

from app.core.command_log import FORMAT, VERSION, read_log
from app.core.config import SessionConfig
from app.core.observation import Waypoint
from app.session.hooks import SessionHook
from app.session.loop import Session
from drivers.base import Driver
from tests.invariant_checks import Input

AXIS_KEYS = (("d", "a"), ("w", "s"), ("r", "f"), ("i", "k"), ("o", "u"), ("l", "j"))  # keyboard (+, -) per axis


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

    def settle(self) -> None:
        """Let what was just written reach the driver's end (bounded)."""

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

    def settle(self) -> None:
        os.sched_yield()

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

    def settle(self) -> None:
        self.link.port.wait_readable(1.0)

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

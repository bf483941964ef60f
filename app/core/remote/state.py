"""The per-tick state message (kind 7, ``hmm/<sid>/state``): what the station shows and its driver observes.

Layout after the header: u32 tick, f64 loop time [s], f64 server clock [s] at publication, str holder (the
controlling station, "" none), u8 health (index into HEALTH), str health message, u8 flags (FLAGS, bit i = name
i), u32 echo (seq of the newest command received from the holder, 0 none), f64 command age [s] (input to valve, end
to end; NaN when no command), u8 mode, u8 frame, u8 gripper, f64 speed_scale (of the command the loop acted on),
str limiter, f64 severity, f64 gripper opening [m], vec q [rad], vec qd [rad/s], 3 f64 tool position [m], 9 f64
tool rotation (row-major), str task phase, f64 task progress in [0, 1].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from app.core.observation import Observation
from app.core.remote.codec import ProtocolError, Reader, Writer
from app.core.remote.messages import FRAMES, GRIPPERS, MODES

HEALTH = ("disconnected", "ok", "stale", "fault")  # u8 index -> HealthState value
FLAGS = ("estop", "armed", "enable", "in_contact", "success", "finished")  # bit i of the flags byte


@dataclass(frozen=True)
class StateMessage:
    """One control tick as the server saw it (see module docstring; shapes (n,) for q and qd)."""

    KIND = 7
    tick: int
    time_s: float
    clock_s: float
    holder: str = ""
    health: str = "ok"
    health_message: str = ""
    estop: bool = False
    armed: bool = False
    enable: bool = False
    in_contact: bool = False
    success: bool = False
    finished: bool = False
    echo_seq: int = 0
    command_age_s: float = math.nan
    mode: str = "twist"
    frame: str = "base"
    gripper: str = "hold"
    speed_scale: float = 1.0
    limiter: str = ""
    severity: float = 0.0
    gripper_opening_m: float = 0.0
    q: tuple[float, ...] = ()
    qd: tuple[float, ...] = ()
    tool_position: tuple[float, ...] = (0.0, 0.0, 0.0)
    tool_rotation: tuple[float, ...] = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    phase: str = ""
    progress: float = 0.0

    def encode(self) -> bytes:
        flags = sum(1 << i for i, name in enumerate(FLAGS) if getattr(self, name))
        w = Writer(self.KIND).u32(self.tick).f64(self.time_s).f64(self.clock_s).str(self.holder)
        w.u8(HEALTH.index(self.health)).str(self.health_message).u8(flags).u32(self.echo_seq).f64(self.command_age_s)
        w.u8(MODES.index(self.mode)).u8(FRAMES.index(self.frame)).u8(GRIPPERS.index(self.gripper))
        w.f64(self.speed_scale).str(self.limiter).f64(self.severity).f64(self.gripper_opening_m)
        w.vec(self.q).vec(self.qd).floats(self.tool_position).floats(self.tool_rotation)
        return w.str(self.phase).f64(self.progress).bytes()

    @classmethod
    def decode(cls, data: bytes) -> StateMessage:
        r = Reader(data, cls.KIND)
        tick, time_s, clock_s, holder = r.u32(), r.f64(), r.f64(), r.str()
        health, message, flags = r.choice(HEALTH, "health"), r.str(), r.u8()
        if flags >> len(FLAGS):
            raise ProtocolError(f"state flags {flags:#04x} set reserved bits")
        echo, age = r.u32(), r.f64(finite=False)
        mode, frame, gripper = r.choice(MODES, "mode"), r.choice(FRAMES, "frame"), r.choice(GRIPPERS, "gripper")
        speed, limiter, severity, opening = r.f64(), r.str(), r.f64(), r.f64()
        q, qd = r.vec(finite=False), r.vec(finite=False)
        if q is None or qd is None or len(q) != len(qd):
            raise ProtocolError("state q and qd must both be present and of equal length")
        position, rotation, phase, progress = r.floats(3), r.floats(9), r.str(), r.f64()
        r.end()
        named = {name: bool(flags >> i & 1) for i, name in enumerate(FLAGS)}
        return cls(tick, time_s, clock_s, holder, health, message, echo_seq=echo, command_age_s=age, mode=mode,
                   frame=frame, gripper=gripper, speed_scale=speed, limiter=limiter, severity=severity,
                   gripper_opening_m=opening, q=q, qd=qd, tool_position=position, tool_rotation=rotation,
                   phase=phase, progress=progress, **named)

    def observation(self) -> Observation:
        """The arm as an :class:`Observation` (what the station's driver is handed)."""
        return Observation(time_s=self.time_s, q=np.array(self.q), qd=np.array(self.qd),
                           tool_position=np.array(self.tool_position),
                           tool_rotation=np.array(self.tool_rotation).reshape(3, 3),
                           gripper_opening_m=self.gripper_opening_m, limiter=self.limiter, severity=self.severity,
                           in_contact=self.in_contact)

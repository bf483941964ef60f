"""The small remote-protocol messages, each a frozen dataclass with ``encode() -> bytes`` and ``decode(bytes)``.

Layouts after the 4-byte header (:mod:`app.core.remote.codec`; byte for byte in docs/remote.md). All clock
fields [s] are on the *server clock* (the simulator machine's monotonic clock); a station converts with the
offset it estimated through the ``clock`` queryable (:class:`ClockRequest` / :class:`ClockReply`).

- ``CommandMessage`` (kind 1): u32 seq, f64 input time (server clock), u8 flags (bit 0 enable, bit 1 finished),
  u8 mode, u8 frame, u8 gripper, f64 speed_scale, 6 f64 twist, vec jog, vec joint_targets, str source.
- ``EstopMessage`` (kind 2): u32 seq, f64 time (server clock), u8 action (1 stop, 0 reset).
- ``ControlRequest`` (kind 3): u8 action (1 claim, 0 release), str station. ``ControlReply`` (kind 4): u8 result,
  str holder (the controlling station after the request, "" none).
- ``ClockRequest`` (kind 5): f64 station time. ``ClockReply`` (kind 6): f64 station time echoed, f64 server clock.
- ``EventMessage`` (kind 9): f64 loop time, u8 level, str kind, str text; kind ``session_end`` is the last.
- ``FrameMessage`` (kind 10): f64 capture loop time, f64 capture time (server clock), the JPEG bytes to the end.
"""

from __future__ import annotations

from dataclasses import dataclass

from app.core.command import Frame, Gripper, Mode, OperatorCommand
from app.core.errors import CommandError
from app.core.remote.codec import ProtocolError, Reader, Writer

MODES = ("twist", "joint_jog", "joint_position")  # u8 index -> Mode value
FRAMES = ("base", "tool")
GRIPPERS = ("open", "close", "hold")
LEVELS = ("info", "warn", "error")
CONTROL_RESULTS = ("granted", "refused", "released", "not_holder")
END_EVENT = "session_end"  # the kind of the last event a serving session publishes before it closes


@dataclass(frozen=True)
class CommandMessage:
    """One operator command on the wire; ``command.timestamp_s`` is the input time on the server clock [s]."""

    KIND = 1
    seq: int
    command: OperatorCommand
    finished: bool = False

    def encode(self) -> bytes:
        c = self.command
        w = Writer(self.KIND).u32(self.seq).f64(c.timestamp_s).u8(int(c.enable) | int(self.finished) << 1)
        w.u8(MODES.index(c.mode.value)).u8(FRAMES.index(c.frame.value)).u8(GRIPPERS.index(c.gripper.value))
        return w.f64(c.speed_scale).floats(c.twist).vec(c.jog).vec(c.joint_targets).str(c.source).bytes()

    @classmethod
    def decode(cls, data: bytes) -> CommandMessage:
        r = Reader(data, cls.KIND)
        seq, stamp, flags = r.u32(), r.f64(), r.u8()
        if flags & ~0b11:
            raise ProtocolError(f"command flags {flags:#04x} set reserved bits")
        mode, frame, gripper = r.choice(MODES, "mode"), r.choice(FRAMES, "frame"), r.choice(GRIPPERS, "gripper")
        speed, twist, jog, targets, source = r.f64(), r.floats(6), r.vec(), r.vec(), r.str()
        r.end()
        try:
            command = OperatorCommand(timestamp_s=stamp, enable=bool(flags & 1), mode=Mode(mode), twist=twist,
                                      frame=Frame(frame), jog=jog, joint_targets=targets, gripper=Gripper(gripper),
                                      speed_scale=speed, source=source)
        except CommandError as exc:
            raise ProtocolError(f"command {seq} is out of range: {exc}") from None
        return cls(seq, command, bool(flags & 2))


@dataclass(frozen=True)
class EstopMessage:
    """An e-stop (``stop`` True) or e-stop reset from a station; ``time_s`` on the server clock [s]."""

    KIND = 2
    seq: int
    time_s: float
    stop: bool = True

    def encode(self) -> bytes:
        return Writer(self.KIND).u32(self.seq).f64(self.time_s).u8(int(self.stop)).bytes()

    @classmethod
    def decode(cls, data: bytes) -> EstopMessage:
        r = Reader(data, cls.KIND)
        seq, time_s, action = r.u32(), r.f64(), r.u8()
        r.end()
        if action > 1:
            raise ProtocolError(f"e-stop action {action}; valid: 1 stop, 0 reset")
        return cls(seq, time_s, bool(action))


@dataclass(frozen=True)
class ControlRequest:
    """A station asks for control (``claim`` True) or gives it back."""

    KIND = 3
    station: str
    claim: bool = True

    def encode(self) -> bytes:
        return Writer(self.KIND).u8(int(self.claim)).str(self.station).bytes()

    @classmethod
    def decode(cls, data: bytes) -> ControlRequest:
        r = Reader(data, cls.KIND)
        action, station = r.u8(), r.str()
        r.end()
        if action > 1:
            raise ProtocolError(f"control action {action}; valid: 1 claim, 0 release")
        return cls(station, bool(action))


@dataclass(frozen=True)
class ControlReply:
    """The server's answer: ``result`` one of CONTROL_RESULTS, and who holds control now ("" nobody)."""

    KIND = 4
    result: str
    holder: str

    def encode(self) -> bytes:
        return Writer(self.KIND).u8(CONTROL_RESULTS.index(self.result)).str(self.holder).bytes()

    @classmethod
    def decode(cls, data: bytes) -> ControlReply:
        r = Reader(data, cls.KIND)
        result, holder = r.choice(CONTROL_RESULTS, "control result"), r.str()
        r.end()
        return cls(result, holder)


@dataclass(frozen=True)
class ClockRequest:
    """The station's clock [s] when it sent the request."""

    KIND = 5
    station_s: float

    def encode(self) -> bytes:
        return Writer(self.KIND).f64(self.station_s).bytes()

    @classmethod
    def decode(cls, data: bytes) -> ClockRequest:
        r = Reader(data, cls.KIND)
        value = r.f64()
        r.end()
        return cls(value)


@dataclass(frozen=True)
class ClockReply:
    """The request's station time echoed and the server clock [s] when the server answered."""

    KIND = 6
    station_s: float
    server_s: float

    def encode(self) -> bytes:
        return Writer(self.KIND).f64(self.station_s).f64(self.server_s).bytes()

    @classmethod
    def decode(cls, data: bytes) -> ClockReply:
        r = Reader(data, cls.KIND)
        station_s, server_s = r.f64(), r.f64()
        r.end()
        return cls(station_s, server_s)


@dataclass(frozen=True)
class EventMessage:
    """A session event at loop time ``time_s`` [s] (level one of LEVELS)."""

    KIND = 9
    time_s: float
    kind: str
    text: str
    level: str = "info"

    def encode(self) -> bytes:
        level = LEVELS.index(self.level) if self.level in LEVELS else 0
        return Writer(self.KIND).f64(self.time_s).u8(level).str(self.kind).str(self.text).bytes()

    @classmethod
    def decode(cls, data: bytes) -> EventMessage:
        r = Reader(data, cls.KIND)
        time_s, level, kind, text = r.f64(), r.choice(LEVELS, "event level"), r.str(), r.str()
        r.end()
        return cls(time_s, kind, text, level)


@dataclass(frozen=True)
class FrameMessage:
    """One camera's JPEG, captured at loop time ``time_s`` [s] = ``clock_s`` [s] on the server clock."""

    KIND = 10
    time_s: float
    clock_s: float
    jpeg: bytes

    def encode(self) -> bytes:
        return Writer(self.KIND).f64(self.time_s).f64(self.clock_s).raw(self.jpeg).bytes()

    @classmethod
    def decode(cls, data: bytes) -> FrameMessage:
        r = Reader(data, cls.KIND)
        time_s, clock_s, jpeg = r.f64(), r.f64(), r.rest()
        if not jpeg.startswith(b"\xff\xd8"):
            raise ProtocolError("camera frame payload is not a JPEG (no FF D8 start marker)")
        return cls(time_s, clock_s, jpeg)

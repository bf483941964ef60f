"""The master arm's downlink (host -> microcontroller): status LEDs, seven force-feedback commands and flags.

Same framing as the uplink (:mod:`drivers.master_arm.protocol`): ``0x00 COBS(payload) 0x00``, CRC-16/CCITT-FALSE.
The payload is 26 bytes, every multi-byte field little-endian:

====== ====== ===================================================================================
offset  size  field
====== ====== ===================================================================================
0       1     downlink version (:data:`DOWNLINK_VERSION`)
1       2     sequence number, +1 per frame, wraps 65535 -> 0
3       1     interface light (Table 2): 0 off, 1 on (green), 2 actuated (orange), 3 fault (red)
4       3     interface LED colour R, G, B, 0..255 (a common-anode LED's duty is 255 - value)
7       1     manipulator light (Table 3): 0 off, 1 on (blue), 2 active (amber), 3 error (red)
8       14    seven int16 force commands, channel 0 first: +-32767 = +-the configured maximum torque,
              positive turns the joint the way its encoder counts rise
22      1     flags (:data:`FLAG_BITS`): bit 0 force feedback on, 1 e-stop, 2 fault, 3 contact, 4 limiter acting,
              5 holding an object; bits 6-7 zero
23      1     limiter severity, 0..255 for 0..1
24      2     CRC-16/CCITT-FALSE of bytes 0..23
====== ====== ===================================================================================

Firmware must drive the PWM outputs only while bit 0 is set, and zero them when no valid frame came for 100 ms.
:class:`DownlinkWriter` sends at most ``rate_hz`` frames per second and never blocks: a frame the port cannot
take now is dropped (counted), one it took in part is finished before the next, so frames are never torn.
"""

from __future__ import annotations

import select
import struct
import time
from collections import Counter
from dataclasses import dataclass

from app.core.errors import ConfigError
from drivers.master_arm.protocol import N_ENCODERS, FrameError, cobs_decode, cobs_encode, crc16

DOWNLINK_VERSION = 1
DOWNLINK_FORMAT = "<BHB3BB7hBBH"  # version, seq, interface, rgb, manipulator, 7 forces, flags, severity, crc
DOWNLINK_SIZE = struct.calcsize(DOWNLINK_FORMAT)  # 26 bytes
DOWNLINK_MAX_ENCODED = DOWNLINK_SIZE + DOWNLINK_SIZE // 254 + 1
FORCE_FULL_SCALE = 32767
INTERFACE_LIGHTS = ("off", "on", "actuated", "fault")  # code = index (Table 2 plus off and fault)
MANIPULATOR_LIGHTS = ("off", "on", "active", "error")  # code = index (Table 3 plus off)
FLAG_BITS = {"force_feedback": 0x01, "estop": 0x02, "fault": 0x04, "contact": 0x08, "limiter": 0x10,
             "holding": 0x20}


@dataclass(frozen=True)
class DownlinkFrame:
    """One downlink frame (see the module docstring).

    Attributes:
        seq: sequence number (16 bit, wraps).
        interface: interface light code (index in :data:`INTERFACE_LIGHTS`); rgb: its colour, 0..255 each.
        manipulator: manipulator light code (index in :data:`MANIPULATOR_LIGHTS`).
        forces: seven force commands in [-32767, 32767] (fraction of the maximum torque times 32767).
        flags: :data:`FLAG_BITS` set; severity: the limiter's severity, 0..255.
    """

    seq: int
    interface: int = 0
    rgb: tuple[int, int, int] = (0, 0, 0)
    manipulator: int = 0
    forces: tuple[int, ...] = (0,) * N_ENCODERS
    flags: int = 0
    severity: int = 0
    version: int = DOWNLINK_VERSION

    def __post_init__(self) -> None:
        if not 0 <= self.interface < len(INTERFACE_LIGHTS) or not 0 <= self.manipulator < len(MANIPULATOR_LIGHTS):
            raise ConfigError(f"light codes: interface 0..{len(INTERFACE_LIGHTS) - 1} {INTERFACE_LIGHTS}, "
                              f"manipulator 0..{len(MANIPULATOR_LIGHTS) - 1} {MANIPULATOR_LIGHTS}")
        if len(self.rgb) != 3 or not all(0 <= c <= 255 for c in self.rgb):
            raise ConfigError(f"rgb must be three values in 0..255, got {self.rgb!r}")
        if len(self.forces) != N_ENCODERS or not all(-FORCE_FULL_SCALE <= f <= FORCE_FULL_SCALE for f in self.forces):
            raise ConfigError(f"forces must be {N_ENCODERS} values in +-{FORCE_FULL_SCALE}, got {self.forces!r}")
        if not 0 <= self.flags < 0x40 or not 0 <= self.severity <= 255:
            raise ConfigError(f"flags must use bits 0-5 ({', '.join(FLAG_BITS)}) and severity 0..255")

    def flag(self, name: str) -> bool:
        """Whether flag ``name`` (a key of :data:`FLAG_BITS`) is set."""
        return bool(self.flags & FLAG_BITS[name])

    @property
    def interface_light(self) -> str:
        """The interface light's state name."""
        return INTERFACE_LIGHTS[self.interface]

    @property
    def manipulator_light(self) -> str:
        """The manipulator light's state name."""
        return MANIPULATOR_LIGHTS[self.manipulator]


def encode_downlink(frame: DownlinkFrame) -> bytes:
    """``frame`` as it goes on the wire: leading 0x00, COBS payload (CRC included), trailing 0x00."""
    body = struct.pack(DOWNLINK_FORMAT[:-1], frame.version, frame.seq & 0xFFFF, frame.interface, *frame.rgb,
                       frame.manipulator, *frame.forces, frame.flags, frame.severity)
    return b"\x00" + cobs_encode(body + struct.pack("<H", crc16(body))) + b"\x00"


def decode_downlink(block: bytes) -> DownlinkFrame:
    """Parse one COBS block; raises FrameError("cobs" | "length" | "crc" | "version" | "range")."""
    if len(block) > DOWNLINK_MAX_ENCODED:
        raise FrameError("length", f"downlink frame has {len(block)} encoded bytes, at most {DOWNLINK_MAX_ENCODED}")
    payload = cobs_decode(block)
    if len(payload) != DOWNLINK_SIZE:
        raise FrameError("length", f"downlink payload has {len(payload)} bytes, expected {DOWNLINK_SIZE}")
    fields = struct.unpack(DOWNLINK_FORMAT, payload)
    if fields[-1] != crc16(payload[:-2]):
        raise FrameError("crc", f"downlink CRC mismatch: frame says 0x{fields[-1]:04X}")
    if fields[0] != DOWNLINK_VERSION:
        raise FrameError("version", f"downlink version {fields[0]}, this side speaks {DOWNLINK_VERSION}")
    try:
        return DownlinkFrame(seq=fields[1], interface=fields[2], rgb=tuple(fields[3:6]), manipulator=fields[6],
                             forces=tuple(fields[7:14]), flags=fields[14], severity=fields[15])
    except ConfigError as exc:
        raise FrameError("range", f"downlink field out of range: {exc}") from None


class DownlinkWriter:
    """Rate-limited, non-blocking frame writer onto a pyserial port (see the module docstring).

    Args:
        rate_hz: at most this many frames per second [Hz] (by the host's monotonic clock).
    """

    def __init__(self, rate_hz: float = 50.0) -> None:
        if not 0.0 < rate_hz <= 1000.0:
            raise ConfigError(f"downlink rate must be in (0, 1000] Hz, got {rate_hz!r}")
        self.period_s = 1.0 / rate_hz
        self.counts = Counter[str]()
        self._pending = b""  # the rest of a frame the port took only in part
        self._last_s = -float("inf")
        self.seq = 0

    def due(self, t_s: float | None = None) -> bool:
        """Whether a frame may be sent at monotonic time ``t_s`` [s] (now when None)."""
        t_s = time.monotonic() if t_s is None else t_s
        return t_s - self._last_s >= self.period_s

    def send(self, port: object, frame_bytes: bytes, t_s: float | None = None, force: bool = False) -> bool:
        """Write one encoded frame (built with sequence number :attr:`seq`) if it is due (or ``force``) and the
        port has room; True when the port took all of it. The sequence number advances with every attempt."""
        t_s = time.monotonic() if t_s is None else t_s
        if not (force or self.due(t_s)):
            return False
        self._last_s = t_s
        self.seq = (self.seq + 1) % 65536
        if self._pending:  # finish the frame the port took in part: the device must never see a torn one
            self._pending = self._pending[self._write(port, self._pending):]
            if self._pending:
                self.counts["downlink_dropped"] += 1
                return False
        written = self._write(port, frame_bytes)
        if written == 0:
            self.counts["downlink_dropped"] += 1
            return False
        self._pending = frame_bytes[written:]
        self.counts["downlink_frames"] += 1
        return not self._pending

    def _write(self, port: object, data: bytes) -> int:
        """Write what the port takes now, without blocking; returns the number of bytes it took."""
        fileno = getattr(port, "fileno", None)
        try:
            if fileno is not None and not select.select([], [fileno()], [], 0)[1]:
                return 0  # full: pyserial's non-blocking write would spin on EAGAIN
            written = port.write(data)  # type: ignore[attr-defined]
        except (OSError, ValueError) as exc:  # serial.SerialException is an OSError
            self.counts[f"downlink_error_{type(exc).__name__}"] += 1
            return 0
        return len(data) if written is None else max(0, min(len(data), int(written)))

"""The phone driver: a non-blocking UDP socket that trusts nothing it receives.

Each poll drains up to ``max_datagrams_per_poll`` datagrams. A datagram from any address but the paired one
(the first sender of a valid packet) is dropped; so is one that is oversized, not UTF-8, not signed with the
pairing key, malformed, off-schema, non-finite, out of range, or (project format) not newer than the last
accepted sequence number. Each drop increments a counter. Without a valid gravity and orientation reading
for ``watchdog_s`` the command is no motion. Nothing in a datagram can raise out of :meth:`poll`.
"""

from __future__ import annotations

import math
import socket
import time
from collections import Counter

from app.core.command import Frame, Gripper, OperatorCommand, stop_command
from app.core.errors import DriverError
from app.core.observation import Observation
from drivers.base import Driver, Health, HealthState
from drivers.phone.apps import decode_datagram
from drivers.phone.mapping import PhoneMapper
from drivers.phone.packets import PacketRejected, PhoneButtons, PhoneSample


class PhoneDriver(Driver):
    """UDP phone interface (see the module docstring; packet formats in :mod:`drivers.phone.packets`).

    Args:
        bind: local address to listen on ("0.0.0.0": every interface; "127.0.0.1": this machine only).
        port: UDP port (0: any free port; see :attr:`address`).
        pair_key: HMAC-SHA256 key every datagram must be signed with (None: unsigned packets accepted).
        mapping: ``unit`` or ``seed`` (see :mod:`drivers.phone.mapping`); orientation_gain [1/rad].
        watchdog_s: silence [s] after which the command is no motion.
        max_packet_bytes: larger datagrams are dropped; max_datagrams_per_poll bounds one poll's work.
    """

    name = "phone"

    def __init__(self, bind: str = "0.0.0.0", port: int = 5555, pair_key: bytes | None = None,
                 mapping: str = "unit", orientation_gain: float = 2.0, watchdog_s: float = 0.25,
                 max_packet_bytes: int = 2048, max_datagrams_per_poll: int = 64) -> None:
        if not 0 <= port <= 65535:
            raise DriverError(f"phone: UDP port must be in 0..65535, got {port}")
        if not watchdog_s > 0 or not max_packet_bytes > 0 or not max_datagrams_per_poll > 0:
            raise DriverError("phone: watchdog_s [s], max_packet_bytes and max_datagrams_per_poll must be > 0")
        if pair_key is not None and len(pair_key) < 8:
            raise DriverError("phone: --pair-key must be at least 8 bytes; use a long random string")
        self.bind, self.port, self.pair_key = bind, port, pair_key
        self.mapper = PhoneMapper(mapping, orientation_gain)
        self.stale_after_s = watchdog_s
        self.max_packet_bytes, self.max_datagrams_per_poll = max_packet_bytes, max_datagrams_per_poll
        self.console_buttons = PhoneButtons()  # buttons the operator console supplies (apps without buttons)
        self.peer: tuple | None = None
        self._sock: socket.socket | None = None
        self._counts = Counter[str]()
        self._last_seq: int | None = None
        self._gravity: tuple[tuple[float, float, float], float] | None = None  # (value, monotonic time [s])
        self._orientation: tuple[tuple[float, float, float], float] | None = None
        self._buttons: tuple[PhoneButtons, float] | None = None
        self._phone_time_s = math.nan
        self._fresh = False

    @property
    def address(self) -> tuple:
        """The bound (host, port) (useful with port 0)."""
        if self._sock is None:
            raise DriverError("phone driver is not connected")
        return self._sock.getsockname()

    def connect(self) -> None:
        family = socket.AF_INET6 if ":" in self.bind else socket.AF_INET
        sock = socket.socket(family, socket.SOCK_DGRAM)
        try:
            sock.bind((self.bind, self.port))
        except OSError as exc:
            sock.close()
            raise DriverError(f"cannot listen for the phone on UDP {self.bind}:{self.port}: {exc}. Choose another "
                              "--udp-port, free this one, or check --udp-bind is an address of this machine") from exc
        sock.setblocking(False)
        self._sock = sock

    def disconnect(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    def _receive(self, t: float) -> None:
        assert self._sock is not None
        for _ in range(self.max_datagrams_per_poll):
            try:
                data, addr = self._sock.recvfrom(self.max_packet_bytes + 1)
            except BlockingIOError:
                return
            except OSError as exc:  # e.g. ICMP errors reported on the socket; counted, the socket stays open
                self._counts[f"socket_error_{type(exc).__name__}"] += 1
                return
            self._counts["received"] += 1
            if self.peer is not None and addr != self.peer:
                self._counts["foreign_sender"] += 1
                continue
            if len(data) > self.max_packet_bytes:
                self._counts["oversize"] += 1
                continue
            try:
                sample = decode_datagram(data, self.pair_key)
            except PacketRejected as exc:
                self._counts[exc.counter] += 1
                continue
            if not self._in_sequence(sample):
                self._counts["replayed"] += 1
                continue
            self.peer = self.peer or addr
            self._counts["accepted"] += 1
            self._store(sample, t)

    def _in_sequence(self, sample: PhoneSample) -> bool:
        """Project packets must be newer than the last accepted one (unsigned: unless the link went stale)."""
        if sample.seq is None:
            return True
        if self._last_seq is not None and sample.seq <= self._last_seq and (self.pair_key or self._fresh):
            return False
        self._last_seq = sample.seq
        return True

    def _store(self, sample: PhoneSample, t: float) -> None:
        if sample.gravity_mps2 is not None:
            self._gravity = (sample.gravity_mps2, t)
        if sample.orientation_rad is not None:
            self._orientation = (sample.orientation_rad, t)
        if sample.buttons is not None:
            self._buttons = (sample.buttons, t)
        if sample.phone_time_s is not None:
            self._phone_time_s = sample.phone_time_s

    def poll(self, now_s: float, obs: Observation | None) -> OperatorCommand | None:
        if self._sock is None:
            return None
        self._receive(time.monotonic())
        t = time.monotonic()
        limit = self.stale_after_s
        fresh = (self._gravity is not None and self._orientation is not None
                 and t - self._gravity[1] <= limit and t - self._orientation[1] <= limit)
        if self._fresh and not fresh:
            self._counts["watchdog_trips"] += 1
        self._fresh = fresh
        if self._gravity is None or self._orientation is None:
            return None
        if not fresh:
            return stop_command(now_s)
        newest = max(self._gravity[1], self._orientation[1])
        buttons = self.console_buttons
        if self._buttons is not None and t - self._buttons[1] <= limit:
            buttons = buttons | self._buttons[0]
        twist = self.mapper.twist(self._gravity[0], self._orientation[0], buttons)
        enable = buttons.actuate
        gripper = (Gripper.OPEN if buttons.tool else Gripper.CLOSE) if enable else Gripper.HOLD
        return OperatorCommand(timestamp_s=now_s - (t - newest), enable=enable, twist=tuple(twist),
                               frame=Frame.BASE, gripper=gripper, source=self.name)

    @property
    def health(self) -> Health:
        if self._sock is None:
            return Health(HealthState.DISCONNECTED, "phone: not listening")
        host, port = self.address[:2]
        if self.peer is None:
            return Health(HealthState.DISCONNECTED, f"phone: waiting for packets on UDP {host}:{port}")
        if not self._fresh:
            return Health(HealthState.STALE, f"phone {self.peer[0]}: no valid reading for > {self.stale_after_s:g} s")
        return Health(HealthState.OK, f"phone {self.peer[0]}:{self.peer[1]} paired")

    def counters(self) -> dict[str, int]:
        """Datagram counters: received, accepted, foreign_sender, oversize, not_utf8, bad_hmac, malformed,
        schema, non_finite, out_of_range, ignored_sensor, replayed, watchdog_trips."""
        return dict(self._counts)

    def raw_state(self) -> dict[str, float]:
        """Latest readings: gravity [m/s^2], azimuth/pitch/roll [rad], phone time [s], buttons (0/1)."""
        state: dict[str, float] = {"phone_time_s": self._phone_time_s}
        if self._gravity is not None:
            state.update(zip(("gravity_x_mps2", "gravity_y_mps2", "gravity_z_mps2"), self._gravity[0], strict=True))
        if self._orientation is not None:
            state.update(zip(("azimuth_rad", "pitch_rad", "roll_rad"), self._orientation[0], strict=True))
        if self._buttons is not None:
            state.update({f"button_{k}": float(v) for k, v in vars(self._buttons[0]).items()})
        if self.mapper.azimuth0 is not None:
            state["azimuth0_rad"] = self.mapper.azimuth0
        return state

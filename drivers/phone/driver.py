"""The phone driver: a non-blocking UDP socket that trusts nothing it receives.

Each poll drains up to ``max_datagrams_per_poll`` datagrams. A datagram is dropped, and counted, when it
comes from a sender other than the paired one (pairing and re-pairing: :mod:`drivers.phone.pairing`), is
oversized, not UTF-8, not signed with the pairing key, malformed, off-schema, non-finite, out of range, or
(project format) not newer than every accepted sequence number. Without a valid gravity and orientation
reading for ``watchdog_s`` the command is no motion. Nothing in a datagram can raise out of :meth:`poll`.
Buttons come in the project's packets; for the apps that send none, from the console keys
(:mod:`drivers.phone.console`). After a watchdog trip or a re-pair the dead-man must be released and
pressed again. Back to a paired sender of the project's packets goes a status datagram
(:mod:`drivers.phone.downlink`: lights, limiter, contact, vibrate), signed like its packets.
"""

from __future__ import annotations

import logging
import math
import socket
import time
from collections import Counter

from app.core.command import Frame, Gripper, OperatorCommand, stop_command
from app.core.errors import DriverError
from app.core.feedback import Feedback
from app.core.observation import Observation
from drivers.base import Driver, Health, HealthState
from drivers.phone.apps import APP_FORMATS, decode_datagram
from drivers.phone.console import CONSOLE_KEYS, HELP, ConsoleKeys, ConsoleStrip, DeadMan, held_text
from drivers.phone.downlink import StatusSchedule, StatusSender
from drivers.phone.mapping import PhoneMapper
from drivers.phone.packets import BUTTON_NAMES, PacketRejected, PhoneButtons, PhoneSample
from drivers.phone.pairing import Pairing
from drivers.phone.readings import Readings

log = logging.getLogger(__name__)
WILDCARDS = ("0.0.0.0", "::", "")
NOT_DROPS = {"received", "accepted", "watchdog_trips", "re_paired", "operator_unpair"}


class PhoneDriver(Driver):
    """UDP phone interface (see the module docstring; packet formats in :mod:`drivers.phone.apps`).

    Args:
        bind: local address to listen on ("127.0.0.1": this machine only; "0.0.0.0": every interface,
            which a phone on the Wi-Fi needs; without ``pair_key`` anyone there can then pair).
        port: UDP port (0: any free port; see :attr:`address`).
        pair_key: HMAC-SHA256 key every datagram must be signed with (None: unsigned packets accepted).
        mapping: ``unit`` or ``seed`` (see :mod:`drivers.phone.mapping`); orientation_gain [1/rad].
        watchdog_s: silence [s] after which the command is no motion (and another sender may pair).
        max_packet_bytes: larger datagrams are dropped; max_datagrams_per_poll bounds one poll's work.
        status: when status datagrams go back to the phone and how long it vibrates (None: the defaults).
    """

    name = "phone"
    live = True  # a person in real time: the loop is paced to the wall clock
    console_keys: tuple[str, ...] = CONSOLE_KEYS

    def __init__(self, bind: str = "127.0.0.1", port: int = 5555, pair_key: bytes | None = None,
                 mapping: str = "unit", orientation_gain: float = 2.0, watchdog_s: float = 0.25,
                 max_packet_bytes: int = 2048, max_datagrams_per_poll: int = 64,
                 status: StatusSchedule | None = None) -> None:
        if not 0 <= port <= 65535:
            raise DriverError(f"phone: --phone-port must be in 0..65535, got {port}")
        if not 0 < watchdog_s < math.inf or not max_packet_bytes > 0 or not max_datagrams_per_poll > 0:
            raise DriverError("phone: watchdog_s [s] must be finite and > 0, max_packet_bytes and "
                              "max_datagrams_per_poll > 0")
        if pair_key is not None and len(pair_key) < 8:
            raise DriverError("phone: --phone-pair-key must be at least 8 bytes; use a long random string")
        self.bind, self.port, self.pair_key = bind, port, pair_key
        self.mapper = PhoneMapper(mapping, orientation_gain)
        self.stale_after_s = watchdog_s
        self.max_packet_bytes, self.max_datagrams_per_poll = max_packet_bytes, max_datagrams_per_poll
        self.pairing = Pairing(watchdog_s, keyed=pair_key is not None)
        self.keys = ConsoleKeys()  # the console keys: the buttons of apps that send none
        self._console_deadman = DeadMan(armed=False)  # a press must begin while the readings are fresh
        self._packet_deadman = DeadMan(armed=True)  # the phone's own: disarmed by a watchdog trip or re-pair
        self._strip: ConsoleStrip | None = None
        self._sock: socket.socket | None = None
        self._counts = Counter[str]()
        self._source: str | None = None  # format of the last accepted packet
        self.readings = Readings()
        self._fresh = False
        self._awaiting_release = False  # the dead-man is held but needs a fresh press
        self.status = StatusSender(status or StatusSchedule(), pair_key)

    @property
    def peer(self) -> tuple | None:
        """The paired sender's address (None: not paired)."""
        return self.pairing.peer

    @property
    def address(self) -> tuple:
        """The bound (host, port) (useful with port 0)."""
        if self._sock is None:
            raise DriverError("phone driver is not connected")
        return self._sock.getsockname()

    @property
    def open_to_network(self) -> bool:
        """Listening on every interface without a pairing key: anyone on the network can pair."""
        return self.bind in WILDCARDS and self.pair_key is None

    def connect(self) -> None:
        family = socket.AF_INET6 if ":" in self.bind else socket.AF_INET
        sock = socket.socket(family, socket.SOCK_DGRAM)
        try:
            sock.bind((self.bind, self.port))
        except (OSError, OverflowError) as exc:
            sock.close()
            raise DriverError(f"cannot listen for the phone on UDP {self.bind}:{self.port}: {exc}. Choose another "
                              "--phone-port, free this one, or check --phone-bind is an address of this machine"
                              ) from exc
        sock.setblocking(False)
        self._sock = sock
        if self.open_to_network:
            log.warning("phone: listening on every interface (--phone-bind %s) without --phone-pair-key: the first "
                        "sender on the network pairs, and anyone may take over after %g s of silence. Use "
                        "--phone-pair-key, or --phone-bind 127.0.0.1 for this machine only", self.bind or "''",
                        self.stale_after_s)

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
            if not self.pairing.admits(addr, t):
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
            if not self.pairing.in_sequence(sample.seq):
                self._counts["replayed"] += 1
                continue
            self._accept(addr, sample, t)

    def _accept(self, addr: tuple, sample: PhoneSample, t: float) -> None:
        first = self.pairing.peer is None
        message = self.pairing.accept(addr, sample.seq, t)
        if message is not None:
            log.log(logging.INFO if first else logging.WARNING, message)
            if not first:
                self._counts["re_paired"] += 1
                self._disarm()
        self._counts["accepted"] += 1
        self._source = sample.source
        self.readings.store(sample, t)

    def _disarm(self) -> None:
        self._packet_deadman.armed = self._console_deadman.armed = False
        self.mapper.forget_press()

    @property
    def console_buttons(self) -> PhoneButtons:
        """The phone buttons the console keys last reported stand for."""
        return self.keys.buttons

    def on_console_keys(self, pressed: frozenset[str]) -> None:
        """The console keys held now (called every console frame; see :mod:`drivers.phone.console`)."""
        t = time.monotonic()
        if self.keys.update(pressed, t):
            self.repair()
        if not self.keys.buttons.actuate and self.readings.fresh(t, self.stale_after_s):
            self._console_deadman.armed = True  # a release seen while the readings are fresh
        if self._strip is not None:
            self._strip.show(self.console_lines())

    def repair(self) -> None:
        """The operator's re-pair: forget the paired sender; no motion until a new one pairs (and re-press)."""
        message = self.pairing.forget()
        if message is None:
            return
        log.warning(message)
        self._counts["operator_unpair"] += 1
        self._disarm()
        self.readings.clear()
        self._fresh = False

    def attach_surface(self, surface: object) -> None:
        """Show the key help and the buttons in ``surface`` (the console's driver strip)."""
        self._strip = ConsoleStrip(surface)
        self._strip.show(self.console_lines())

    def console_lines(self) -> tuple[str, ...]:
        """What the console strip shows: the key help, the buttons in use and the health message."""
        if self._source in APP_FORMATS:
            keys = f"{self._source} sends no buttons; console keys held: {held_text(self.console_buttons)}"
        elif self._source is not None:
            keys = f"{self._source} packets carry the buttons; P re-pairs"
        else:
            keys = "not paired yet"
        return HELP, keys, self.health.message

    def _buttons_now(self, t: float) -> tuple[PhoneButtons, bool]:
        """The buttons acted on and whether the dead-man enables motion (readings are fresh)."""
        if self._source in APP_FORMATS:
            if not self.keys.fresh(t, self.stale_after_s):  # stale keys: released, and a fresh press is due
                self._console_deadman.armed = False
                return PhoneButtons(), False
            return self.keys.buttons, self._console_deadman.enables(self.keys.buttons.actuate)
        buttons = self.readings.packet_buttons(t, self.stale_after_s)
        return buttons, self._packet_deadman.enables(buttons.actuate)

    def poll(self, now_s: float, obs: Observation | None) -> OperatorCommand | None:
        if self._sock is None:
            return None
        self._receive(time.monotonic())
        t = time.monotonic()
        readings = self.readings
        fresh = readings.fresh(t, self.stale_after_s)
        if self._fresh and not fresh:
            self._counts["watchdog_trips"] += 1
            self._packet_deadman.armed = False
        self._fresh = fresh
        if not fresh:
            self._console_deadman.armed = self._awaiting_release = False
        if not readings.complete:
            return stop_command(now_s) if self._counts["accepted"] else None
        if not fresh:
            return stop_command(now_s)
        assert readings.gravity is not None and readings.orientation is not None
        newest = max(readings.gravity[1], readings.orientation[1])
        buttons, enable = self._buttons_now(t)
        self._awaiting_release = buttons.actuate and not enable
        twist = self.mapper.twist(readings.gravity[0], readings.orientation[0], buttons)
        gripper = (Gripper.OPEN if buttons.tool else Gripper.CLOSE) if enable else Gripper.HOLD
        return OperatorCommand(timestamp_s=now_s - (t - newest), enable=enable, twist=tuple(twist),
                               frame=Frame.BASE, gripper=gripper, source=self.name)

    @property
    def health(self) -> Health:
        if self._sock is None:
            return Health(HealthState.DISCONNECTED, "phone: not listening")
        host, port = self.address[:2]
        peer = self.pairing.peer
        if peer is None:
            drops = {k: v for k, v in self._counts.items() if k not in NOT_DROPS}
            hint = f"; dropped {sum(drops.values())}, most {max(drops, key=drops.get)}" if drops else ""
            lan = " (open to the network: no --phone-pair-key)" if self.open_to_network else ""
            return Health(HealthState.DISCONNECTED, f"phone: waiting for packets on UDP {host}:{port}{lan}{hint}")
        if not self._fresh:
            missing = self.readings.missing()
            lack = f" (never sent {' or '.join(missing)})" if missing else ""
            return Health(HealthState.STALE, f"phone {peer[0]}: no valid reading for > {self.stale_after_s:g} s{lack}")
        message = f"phone {peer[0]}:{peer[1]} paired ({self._source})"
        if self._awaiting_release:
            message += ": release the dead-man and press it again"
        return Health(HealthState.OK, message)

    def counters(self) -> dict[str, int]:
        """Datagram counters: received, accepted, foreign_sender, oversize, not_utf8, bad_hmac, malformed,
        schema, non_finite, out_of_range, ignored_sensor, replayed, watchdog_trips, re_paired, operator_unpair;
        status datagrams back to the phone: status_sent, status_unsent."""
        return {**self._counts, **self.status.counts}

    def send_feedback(self, feedback: Feedback) -> None:
        """A status datagram to the paired phone when due (project-format senders only; never blocks)."""
        peer = self.pairing.peer
        if self._sock is not None and peer is not None and self._source == "project":
            self.status.send(self._sock, peer, feedback)
        else:
            self.status.this_tick = None

    def feedback_state(self) -> dict[str, float]:
        """The newest status sent to the phone (:meth:`drivers.phone.downlink.StatusSender.state`)."""
        return self.status.state()

    def raw_state(self) -> dict[str, float]:
        """Latest readings: gravity [m/s^2], azimuth/pitch/roll [rad], phone time [s], packet buttons and
        console-key buttons (0/1; keys older than the watchdog read 0), whether the dead-man is armed (0/1)."""
        state = self.readings.raw_state()
        keys_fresh = self.keys.fresh(time.monotonic(), self.stale_after_s)
        state.update({f"console_{k}": float(keys_fresh and getattr(self.keys.buttons, k)) for k in BUTTON_NAMES})
        deadman = self._console_deadman if self._source in APP_FORMATS else self._packet_deadman
        state["deadman_armed"] = float(deadman.armed)
        if self.mapper.azimuth0 is not None:
            state["azimuth0_rad"] = self.mapper.azimuth0
        return state

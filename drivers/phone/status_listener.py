"""The phone app's side of the status downlink (:mod:`drivers.phone.downlink`): check, order and describe.

What a phone app does with the driver's status datagrams, used by the emulator and the tests: verify the
signature (with a pairing key), parse strictly, drop anything not newer than the last shown, and turn it into
one line of text.
"""

from __future__ import annotations

import math
import socket

from drivers.phone.downlink import LIGHT_KEYS, STATUS_KEYS, STATUS_VERSION, Status, StatusLight
from drivers.phone.packets import PacketRejected, load_json, verify


def _light(doc: object, what: str) -> StatusLight:
    if not isinstance(doc, dict) or set(doc) != LIGHT_KEYS:
        raise PacketRejected("schema", f"{what} must be an object with keys {sorted(LIGHT_KEYS)}")
    rgb = doc["rgb"]
    if not isinstance(rgb, list) or len(rgb) != 3 or not all(type(c) is int and 0 <= c <= 255 for c in rgb):
        raise PacketRejected("schema", f"{what}.rgb must be three integers in 0..255")
    if not all(isinstance(doc[k], str) for k in ("state", "colour", "reason")):
        raise PacketRejected("schema", f"{what}.state, colour and reason must be strings")
    return StatusLight(doc["state"], doc["colour"], (rgb[0], rgb[1], rgb[2]), doc["reason"])


def decode_status(data: bytes, key: bytes | None = None) -> Status:
    """Parse and check a status datagram (what the phone app does); raises PacketRejected naming the reason."""
    body = verify(data, key) if key is not None else data
    try:
        doc = load_json(body.decode("utf-8"))
    except UnicodeDecodeError:
        raise PacketRejected("not_utf8", "status datagram is not UTF-8") from None
    if not isinstance(doc, dict) or set(doc) != STATUS_KEYS or doc["type"] != "status":
        raise PacketRejected("schema", f"a status datagram has exactly the keys {sorted(STATUS_KEYS)}")
    if doc["version"] != STATUS_VERSION or type(doc["seq"]) is not int or type(doc["vibrate_ms"]) is not int:
        raise PacketRejected("schema", f"version must be {STATUS_VERSION}; seq and vibrate_ms integers")
    flags = ("in_contact", "estop", "fault")
    if not all(type(doc[k]) is bool for k in flags) or not isinstance(doc["limiter"], str):
        raise PacketRejected("schema", "in_contact, estop and fault must be true or false, limiter a string")
    numbers = (doc["time_s"], doc["severity"])
    if not all(type(v) in (int, float) and math.isfinite(v) for v in numbers) or not 0 <= doc["severity"] <= 1:
        raise PacketRejected("schema", "time_s must be a finite number, severity in [0, 1]")
    return Status(doc["seq"], float(doc["time_s"]), _light(doc["interface"], "interface"),
                  _light(doc["manipulator"], "manipulator"), doc["limiter"], float(doc["severity"]),
                  doc["in_contact"], doc["estop"], doc["fault"], doc["vibrate_ms"])


def describe_status(status: Status) -> str:
    """One line for the terminal: both lights (with why), the limiter, contact, e-stop/fault and any vibrate."""
    lights = [f"{name} {light.state} ({light.colour})" + (f": {light.reason}" if light.reason else "")
              for name, light in (("interface", status.interface), ("arm", status.manipulator))]
    extra = [f"limiter {status.limiter} {status.severity:.2f}" * bool(status.limiter),
             "contact" * status.in_contact, "E-STOP" * status.estop, "FAULT" * status.fault,
             f"vibrate {status.vibrate_ms} ms" * bool(status.vibrate_ms)]
    return "; ".join(lights + [e for e in extra if e])


class StatusListener:
    """The phone's side: reads status datagrams from its socket (never blocks), keeps the newest 100."""

    def __init__(self, sock: socket.socket, key: bytes | None) -> None:
        self.sock, self.key = sock, key
        self.rejected = self.accepted = 0
        self.received: list[Status] = []  # the newest 100

    def drain(self) -> list[Status]:
        """Every valid, newer status waiting on the socket."""
        out = []
        while True:
            try:
                data = self.sock.recv(4096, socket.MSG_DONTWAIT)
            except OSError:  # BlockingIOError: nothing waiting; ICMP errors: the driver is not there (yet)
                return out
            try:
                status = decode_status(data, self.key)
            except PacketRejected:
                self.rejected += 1
                continue
            if self.received and status.seq <= self.received[-1].seq:
                self.rejected += 1  # a replayed or late status: a phone shows only newer ones
                continue
            self.accepted += 1
            self.received = [*self.received[-99:], status]
            out.append(status)

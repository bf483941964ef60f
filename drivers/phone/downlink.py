"""The phone driver's status datagram back to the paired phone: lights, limiter, contact and a vibrate request.

One UTF-8 JSON object per datagram, sent from the driver's UDP port to the address the paired phone sends from
(project-format senders only: the apps listen for nothing), signed like the uplink when a pairing key is set
(``BODY + b"\\n" + hex(HMAC-SHA256(key, BODY))``)::

    {"version": 1, "type": "status", "seq": 1718000000456, "time_s": 12.34,
     "interface": {"state": "actuated", "colour": "orange", "rgb": [255, 140, 0], "reason": "phone ... paired"},
     "manipulator": {"state": "active", "colour": "amber", "rgb": [255, 191, 0], "reason": ""},
     "limiter": "position", "severity": 0.4, "in_contact": false, "estop": false, "fault": false,
     "vibrate_ms": 200}

``seq`` rises with every datagram (it starts at Unix time in ms, so it keeps rising across restarts): the phone
drops any status not newer than the last it showed. ``vibrate_ms`` > 0 asks the phone to vibrate that long once: it
is set on the tick a limiter starts acting or contact begins. The ``"type"`` key makes a status datagram reflected
back at the driver a schema error there, never a command.
"""

from __future__ import annotations

import json
import math
import socket
import time
from dataclasses import dataclass, field

from app.core.errors import ConfigError
from drivers.phone.packets import PacketRejected, load_json, sign, verify

STATUS_VERSION = 1
MAX_REASON_CHARS = 200
STATUS_KEYS = {"version", "type", "seq", "time_s", "interface", "manipulator", "limiter", "severity", "in_contact",
               "estop", "fault", "vibrate_ms"}
LIGHT_KEYS = {"state", "colour", "rgb", "reason"}


@dataclass(frozen=True)
class StatusLight:
    """One status light: state name, colour name, RGB (0..255 each) and why ("" when nothing to say)."""

    state: str = "off"
    colour: str = "dark"
    rgb: tuple[int, int, int] = (60, 60, 60)
    reason: str = ""


@dataclass(frozen=True)
class Status:
    """What one status datagram says (see the module docstring); ``time_s`` is the loop time [s]."""

    seq: int
    time_s: float
    interface: StatusLight = field(default_factory=StatusLight)
    manipulator: StatusLight = field(default_factory=StatusLight)
    limiter: str = ""
    severity: float = 0.0
    in_contact: bool = False
    estop: bool = False
    fault: bool = False
    vibrate_ms: int = 0


def _light_doc(light: StatusLight) -> dict:
    return {"state": light.state, "colour": light.colour, "rgb": list(light.rgb),
            "reason": light.reason[:MAX_REASON_CHARS]}


def encode_status(status: Status, key: bytes | None = None) -> bytes:
    """The datagram for ``status`` (signed when ``key`` is given)."""
    doc = {"version": STATUS_VERSION, "type": "status", "seq": status.seq, "time_s": round(status.time_s, 4),
           "interface": _light_doc(status.interface), "manipulator": _light_doc(status.manipulator),
           "limiter": status.limiter, "severity": round(status.severity, 3), "in_contact": status.in_contact,
           "estop": status.estop, "fault": status.fault, "vibrate_ms": status.vibrate_ms}
    body = json.dumps(doc, separators=(",", ":")).encode()
    return body if key is None else sign(body, key)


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


class StatusSchedule:
    """When to send a status and how long to vibrate: at ``rate_hz``, at once when what it shows changes
    (at most ``max_rate_hz``), with a vibrate of ``limit_vibrate_ms`` [ms] when a limiter starts acting and
    ``contact_vibrate_ms`` [ms] when contact begins (kept until a datagram carries it)."""

    def __init__(self, rate_hz: float = 10.0, max_rate_hz: float = 50.0, limit_vibrate_ms: int = 200,
                 contact_vibrate_ms: int = 120) -> None:
        if not 0 < rate_hz <= max_rate_hz <= 1000 or limit_vibrate_ms < 0 or contact_vibrate_ms < 0:
            raise ConfigError("phone status: need 0 < rate_hz <= max_rate_hz <= 1000 [Hz] and vibrate times >= 0 [ms]")
        self.period_s, self.min_gap_s = 1.0 / rate_hz, 1.0 / max_rate_hz
        self.limit_vibrate_ms, self.contact_vibrate_ms = limit_vibrate_ms, contact_vibrate_ms
        self.seq = int(time.time() * 1000)
        self._sent_s = -math.inf
        self._shown: tuple | None = None
        self._limiter = self._contact = False
        self._vibrate_ms = 0

    def next(self, status: Status, t_s: float) -> Status | None:
        """The status to send at monotonic time ``t_s`` [s] (``seq`` and ``vibrate_ms`` filled in), or None."""
        limiter, contact = bool(status.limiter), status.in_contact
        if limiter and not self._limiter:
            self._vibrate_ms = max(self._vibrate_ms, self.limit_vibrate_ms)
        if contact and not self._contact:
            self._vibrate_ms = max(self._vibrate_ms, self.contact_vibrate_ms)
        self._limiter, self._contact = limiter, contact
        shown = (status.interface, status.manipulator, status.limiter, contact, status.estop, status.fault)
        urgent = shown != self._shown or self._vibrate_ms > 0
        gap = t_s - self._sent_s
        if not (gap >= self.period_s or (urgent and gap >= self.min_gap_s)):
            return None
        self.seq += 1
        out = Status(self.seq, status.time_s, status.interface, status.manipulator, status.limiter,
                     status.severity, contact, status.estop, status.fault, self._vibrate_ms)
        self._sent_s, self._shown, self._vibrate_ms = t_s, shown, 0
        return out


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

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
from collections import Counter
from dataclasses import dataclass, field

from app.core.errors import ConfigError
from app.core.feedback import Feedback, LightState
from drivers.phone.packets import sign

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


class StatusSender:
    """The driver's side: turns the loop's Feedback into status datagrams to the paired phone, on ``schedule``.

    Args:
        schedule: when to send and how long to vibrate; key: the pairing key to sign with (None: unsigned).
    """

    def __init__(self, schedule: StatusSchedule, key: bytes | None) -> None:
        self.schedule, self.key = schedule, key
        self.counts = Counter[str]()
        self.last: Status | None = None  # the newest status sent
        self.this_tick: Status | None = None  # the status sent by the latest call (None: none then)

    def send(self, sock: socket.socket, peer: tuple, feedback: Feedback) -> None:
        """Send this tick's status to ``peer`` if one is due (never blocks; a failed send is counted)."""
        self.this_tick = None
        status = self.schedule.next(Status(0, feedback.time_s, _from_light(feedback.interface),
                                           _from_light(feedback.manipulator), feedback.limiter, feedback.severity,
                                           feedback.in_contact, feedback.estop, feedback.fault), time.monotonic())
        if status is None:
            return
        try:
            sock.sendto(encode_status(status, self.key), socket.MSG_DONTWAIT, peer)
        except OSError:  # a full socket buffer or an unreachable phone: the next status carries the news
            self.counts["status_unsent"] += 1
            return
        self.counts["status_sent"] += 1
        self.last = self.this_tick = status

    def state(self) -> dict[str, float]:
        """The newest status sent: interface LED colour (0..255), limiter acting and contact (0/1), and the vibrate
        time [ms] asked for by the latest call (0 when it sent none)."""
        if self.last is None:
            return {}
        r, g, b = self.last.interface.rgb
        return {"led_r": float(r), "led_g": float(g), "led_b": float(b), "limiter": float(bool(self.last.limiter)),
                "contact": float(self.last.in_contact),
                "vibrate_ms": float(self.this_tick.vibrate_ms if self.this_tick is not None else 0)}


def _from_light(light: LightState) -> StatusLight:
    return StatusLight(light.state, light.colour, light.rgb, light.reason)

"""Opening the Zenoh session of either side, and the quality of service of every stream (docs/remote.md).

Peer mode, no router needed: the simulator listens on an endpoint (``tcp/127.0.0.1:7447``) and a station connects
to it; both may instead connect to a ``zenohd`` router. Multicast scouting is off, so only the endpoints given
are used (two sessions on one machine never find each other by accident). The link lease is ``lease_s``: a
station whose link goes silent without closing is declared lost after at most that long (a killed process
closes its TCP connection and is lost at once).

Streams: the e-stop is reliable at the highest priority and blocks rather than drop; commands are express
(sent at once, not batched) one step below, and dropped rather than queued (the next one supersedes it); state,
feedback and events are data; camera frames are droppable at the lowest priority, so they never delay a command.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass

import zenoh

from app.core.errors import ConfigError, DriverError

_ENDPOINT = re.compile(r"(tcp|udp|quic|tls|unixsock-stream|ws)/\S+")


def check_endpoint(text: str) -> str:
    """``text`` if it looks like a Zenoh endpoint (``tcp/HOST:PORT``), else ConfigError."""
    if not isinstance(text, str) or not _ENDPOINT.fullmatch(text):
        raise ConfigError(f"endpoint {text!r}: write PROTOCOL/ADDRESS, e.g. tcp/127.0.0.1:7447 or tcp/[::]:7447")
    return text


@dataclass(frozen=True)
class LinkSettings:
    """Where a side listens and what it connects to, and the link lease [s]."""

    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    lease_s: float = 3.0

    def __post_init__(self) -> None:
        for endpoint in self.listen + self.connect:
            check_endpoint(endpoint)
        if not 0.1 <= self.lease_s <= 60:
            raise ConfigError(f"link lease {self.lease_s!r} s: choose 0.1 to 60 s")


def open_session(settings: LinkSettings) -> zenoh.Session:
    """A Zenoh peer session on ``settings``; DriverError says what to check if it cannot open."""
    config = zenoh.Config()
    for key, value in (("mode", "peer"), ("listen/endpoints", list(settings.listen)),
                       ("connect/endpoints", list(settings.connect)), ("scouting/multicast/enabled", False),
                       ("transport/link/tx/lease", round(settings.lease_s * 1000)),
                       ("transport/link/tx/keep_alive", 4)):
        config.insert_json5(key, json.dumps(value))
    try:
        return zenoh.open(config)
    except zenoh.ZError as exc:
        where = ", ".join(settings.listen + settings.connect) or "no endpoint"
        raise DriverError(f"cannot open the Zenoh link on {where} ({exc}); check the endpoint is free (listen) or "
                          "reachable (connect)") from None


STREAMS = {  # stream -> declare_publisher keyword arguments
    "estop": {"priority": zenoh.Priority.REAL_TIME, "congestion_control": zenoh.CongestionControl.BLOCK,
              "reliability": zenoh.Reliability.RELIABLE, "express": True},
    "command": {"priority": zenoh.Priority.INTERACTIVE_HIGH, "congestion_control": zenoh.CongestionControl.DROP,
                "express": True},
    "state": {"priority": zenoh.Priority.DATA_HIGH, "congestion_control": zenoh.CongestionControl.DROP,
              "express": True},
    "feedback": {"priority": zenoh.Priority.DATA_HIGH, "congestion_control": zenoh.CongestionControl.DROP,
                 "express": True},
    "event": {"priority": zenoh.Priority.DATA, "reliability": zenoh.Reliability.RELIABLE},
    "camera": {"priority": zenoh.Priority.DATA_LOW, "congestion_control": zenoh.CongestionControl.DROP,
               "reliability": zenoh.Reliability.BEST_EFFORT},
}


def publisher(session: zenoh.Session, key: str, stream: str) -> zenoh.Publisher:
    """A publisher on ``key`` with the quality of service of ``stream`` (a key of STREAMS)."""
    return session.declare_publisher(key, **STREAMS[stream])


def query(session: zenoh.Session, key: str, payload: bytes, timeout_s: float) -> bytes | None:
    """The first successful reply's payload to a query on ``key``, or None when nobody answered in time."""
    for reply in session.get(key, payload=payload, timeout=timeout_s):
        if reply.ok is not None:
            return reply.ok.payload.to_bytes()
    return None

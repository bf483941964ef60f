"""The station's end of the link: its liveliness token, the server's queryables, its command and e-stop
publishers, and non-blocking channels of what the server publishes (newest state and feedback, every event,
the newest frame of each camera). States and frames are taken from Zenoh's thread with their arrival time, so
the round trip and the video age are measured to the moment they arrived, not to the station's next period.
Everything here is Zenoh; the station's loop is :mod:`app.remote.station`."""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field

import zenoh

from app.core.command import OperatorCommand
from app.core.errors import DriverError, HmmError
from app.core.remote.feedback import FeedbackMessage
from app.core.remote.info import SessionDescription
from app.core.remote.keys import KeySpace
from app.core.remote.messages import (
    CommandMessage,
    ControlReply,
    ControlRequest,
    EstopMessage,
    EventMessage,
    FrameMessage,
)
from app.core.remote.state import StateMessage
from drivers.remote.link import LinkSettings, open_session, publisher, query


@dataclass
class Inbox:
    """What arrived since the last drain: the newest state and its arrival [s] (station clock), the newest
    feedback, every event, the newest frame per camera with its arrival [s]."""

    state: StateMessage | None = None
    state_arrival_s: float = 0.0
    feedback: FeedbackMessage | None = None
    events: list[EventMessage] = field(default_factory=list)
    frames: dict[str, tuple[FrameMessage, float]] = field(default_factory=dict)
    malformed: int = 0


class StationLink:
    """One station on session ``keys`` (see module docstring); ``station`` is its name on the keys."""

    def __init__(self, keys: KeySpace, settings: LinkSettings, station: str) -> None:
        self.keys, self.settings, self.station = keys, settings, station
        self.z: zenoh.Session | None = None
        self.server_up = False

    def open(self) -> None:
        k, z = self.keys, open_session(self.settings)
        self.z = z
        self._token = z.liveliness().declare_token(k.station(self.station))
        self._server = z.liveliness().declare_subscriber(k.server, zenoh.handlers.FifoChannel(16), history=True)
        self._states: deque[tuple[float, bytes]] = deque(maxlen=4)  # (arrival [s], payload), newest last
        self._frames: deque[tuple[float, str, bytes]] = deque(maxlen=16)
        self._state = z.declare_subscriber(k.state, lambda s: self._states.append(
            (time.monotonic(), s.payload.to_bytes())))
        self._frame = z.declare_subscriber(k.camera(), lambda s: self._frames.append(
            (time.monotonic(), str(s.key_expr), s.payload.to_bytes())))
        self._feedback = z.declare_subscriber(k.feedback, zenoh.handlers.RingChannel(4))
        self._events = z.declare_subscriber(k.event, zenoh.handlers.FifoChannel(1024))
        self._command = publisher(z, k.command(self.station), "command")
        self._estop = publisher(z, k.estop(self.station), "estop")
        self._estop_seq = 0

    def close(self) -> None:
        z, self.z = self.z, None
        if z is not None:
            z.close()

    def __enter__(self) -> StationLink:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def fetch_info(self, timeout_s: float) -> SessionDescription:
        """The session description; DriverError if no server answers within ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        while True:
            payload = query(self.z, self.keys.info, b"", 0.5)
            if payload is not None:
                return SessionDescription.decode(payload)
            if time.monotonic() >= deadline:
                raise DriverError(f"no simulator answered on {self.keys.info} within {timeout_s:g} s; start "
                                  "'python main.py serve' first, and check --connect and --remote-session")
            time.sleep(0.1)

    def control(self, claim: bool, timeout_s: float = 1.0) -> ControlReply | None:
        """Claim or release control; None when the server did not answer."""
        payload = query(self.z, self.keys.control, ControlRequest(self.station, claim).encode(), timeout_s)
        try:
            return None if payload is None else ControlReply.decode(payload)
        except HmmError:
            return None

    def send_command(self, seq: int, command: OperatorCommand, finished: bool = False) -> None:
        """Publish ``command`` (its timestamp already on the server clock)."""
        self._command.put(CommandMessage(seq, command, finished).encode())

    def send_estop(self, stop: bool, server_s: float) -> None:
        """Publish an e-stop (``stop``) or an e-stop reset, reliably at the highest priority."""
        self._estop_seq += 1
        self._estop.put(EstopMessage(self._estop_seq, server_s, stop).encode())

    def drain(self) -> Inbox:
        """Everything that arrived since the last call (never blocks)."""
        box = Inbox()
        while (sample := self._server.try_recv()) is not None:
            self.server_up = sample.kind == zenoh.SampleKind.PUT
        while self._states:
            arrived, payload = self._states.popleft()
            try:
                box.state, box.state_arrival_s = StateMessage.decode(payload), arrived
            except HmmError:
                box.malformed += 1
        while self._frames:
            arrived, key, payload = self._frames.popleft()
            try:
                box.frames[self.keys.last_chunk(key)] = (FrameMessage.decode(payload), arrived)
            except HmmError:
                box.malformed += 1
        for channel, decode in ((self._events, EventMessage.decode), (self._feedback, FeedbackMessage.decode)):
            while (sample := channel.try_recv()) is not None:
                try:
                    msg = decode(sample.payload.to_bytes())
                except HmmError:
                    box.malformed += 1
                    continue
                if channel is self._events:
                    box.events.append(msg)
                else:
                    box.feedback = msg
        return box

"""The ``remote`` driver: operator commands from a station over Zenoh (docs/remote.md).

Each poll drains what arrived since the last one (non-blocking channels): station liveliness, control claims,
e-stops, commands. It returns the newest command of the controlling station, re-stamped on the loop clock with its
end-to-end age (``timestamp_s = now_s - (server clock now - input time)``: the station stamps input on the server
clock through its estimated offset), so the loop's staleness rule, the command log and the input-to-valve latency
all see the real age. The watchdog ``stale_after_s`` (0.1 s) stops motion if the link goes silent; a lost station
(its liveliness token gone), an e-stop or a change of holder return the stop command at once and disarm (see
:mod:`drivers.remote.control`). The clock and info queryables answer from Zenoh's threads, the rest only here.
"""

from __future__ import annotations

import dataclasses
import time
from collections import deque
from collections.abc import Callable

import zenoh

from app.core.command import OperatorCommand, stop_command
from app.core.errors import HmmError
from app.core.feedback import Feedback
from app.core.observation import Observation
from app.core.remote.feedback import FeedbackMessage
from app.core.remote.info import SessionDescription
from app.core.remote.keys import KeySpace
from app.core.remote.messages import (
    ClockReply,
    ClockRequest,
    CommandMessage,
    ControlReply,
    ControlRequest,
    EstopMessage,
)
from drivers.base import Driver, Health, HealthState
from drivers.remote.config import RemoteConfig
from drivers.remote.control import ControlState
from drivers.remote.link import open_session, publisher


class RemoteDriver(Driver):
    """Commands of the controlling station (see module docstring). ``describe`` sets what ``info`` answers."""

    name = "remote"
    live = True  # a person at the station, with a wall-clock watchdog: the serving session keeps the wall clock

    def __init__(self, settings: RemoteConfig | None = None, description: SessionDescription | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.settings = settings or RemoteConfig()
        self.keys = KeySpace(self.settings.session_id)
        self.stale_after_s = self.settings.watchdog_s
        self.clock = clock  # the server clock [s]
        self._info = b"" if description is None else description.encode()
        self._z: zenoh.Session | None = None
        self._entities: list = []
        self.control = ControlState()
        self._notes: deque[tuple[str, str, str]] = deque(maxlen=256)  # (kind, text, level): control events
        self._reset_run()

    def _reset_run(self) -> None:
        self.control = ControlState()
        self.echo_seq = 0  # seq of the newest command received from the holder
        self._last_seq = 0
        self._pending: CommandMessage | None = None
        self._blocked = True  # the last command handed out was the stop command of a block (loss, e-stop)
        self._last_command_s = -1.0  # server clock of the newest holder command
        self._finished = False
        self.counts = dict.fromkeys(("received", "malformed", "observer_commands", "out_of_order", "clock_ahead"), 0)

    def describe(self, description: SessionDescription) -> None:
        """What the ``info`` queryable answers from now on."""
        self._info = description.encode()

    # -- lifecycle ----------------------------------------------------------------------------------------
    def connect(self) -> None:
        if self._z is not None:
            return
        self._reset_run()
        z = open_session(self.settings.link)
        k = self.keys
        try:
            self._entities = [
                z.liveliness().declare_token(k.server),
                z.declare_queryable(k.clock, self._answer_clock),
                z.declare_queryable(k.info, self._answer_info),
            ]
            self._live = z.liveliness().declare_subscriber(k.station(), zenoh.handlers.FifoChannel(256), history=True)
            self._estops = z.declare_subscriber(k.estop(), zenoh.handlers.FifoChannel(256))
            self._claims = z.declare_queryable(k.control, zenoh.handlers.FifoChannel(64))
            self._commands = z.declare_subscriber(k.command(), zenoh.handlers.RingChannel(64))
            self.publishers = {name: publisher(z, key, name) for name, key in
                               (("state", k.state), ("feedback", k.feedback), ("event", k.event))}
        except BaseException:
            z.close()
            raise
        self._z = z
        self._cameras: dict[str, zenoh.Publisher] = {}

    def disconnect(self) -> None:
        z, self._z = self._z, None
        if z is not None:
            z.close()
        self._entities = []

    def publish(self, stream: str, payload: bytes) -> None:
        """Put ``payload`` on ``state``, ``feedback`` or ``event`` (nothing when disconnected)."""
        if self._z is not None:
            self.publishers[stream].put(payload)

    def publish_frame(self, camera: str, payload: bytes) -> None:
        """Put a camera frame on ``camera/<camera>`` (droppable, lowest priority)."""
        if self._z is None:
            return
        if camera not in self._cameras:
            self._cameras[camera] = publisher(self._z, self.keys.camera(camera), "camera")
        self._cameras[camera].put(payload)

    # -- queryables answered from Zenoh's threads ---------------------------------------------------------
    def _answer_clock(self, query: zenoh.Query) -> None:
        now = self.clock()
        try:
            request = ClockRequest.decode(query.payload.to_bytes() if query.payload is not None else b"")
        except HmmError:
            return
        query.reply(query.key_expr, ClockReply(request.station_s, now).encode(), express=True)

    def _answer_info(self, query: zenoh.Query) -> None:
        if self._info:
            query.reply(query.key_expr, self._info)

    # -- draining, once per poll --------------------------------------------------------------------------
    def _note(self, kind: str, text: str, level: str = "info") -> None:
        self._notes.append((kind, text, level))

    def drain_notes(self) -> list[tuple[str, str, str]]:
        """Control events since the last call: (kind, text, level), for the session's event log."""
        notes = list(self._notes)
        self._notes.clear()
        return notes

    def _drain(self) -> None:
        c, keys = self.control, self.keys
        while (sample := self._live.try_recv()) is not None:
            station = keys.last_chunk(sample.key_expr)
            if sample.kind == zenoh.SampleKind.PUT:
                c.appeared(station)
            elif c.vanished(station):
                self._pending = None
                self._note("station_lost", c.fault, "error")
        while (sample := self._estops.try_recv()) is not None:
            self._estop(keys.last_chunk(sample.key_expr), sample.payload.to_bytes())
        while (query := self._claims.try_recv()) is not None:
            self._claim(query)
        while (sample := self._commands.try_recv()) is not None:
            self._command(keys.last_chunk(sample.key_expr), sample.payload.to_bytes())

    def _estop(self, station: str, payload: bytes) -> None:
        try:
            msg = EstopMessage.decode(payload)
        except HmmError:
            self.counts["malformed"] += 1
            return
        if msg.stop and self.control.estop(station or "?"):
            self._pending = None
            self._note("estop", f"e-stop latched by station {station}; the controlling station resets it", "error")
        elif not msg.stop and self.control.reset(station):
            self._note("estop_reset", f"e-stop reset by station {station}; press the dead-man afresh")

    def _claim(self, query: zenoh.Query) -> None:
        c = self.control
        try:
            request = ControlRequest.decode(query.payload.to_bytes() if query.payload is not None else b"")
        except HmmError:
            self.counts["malformed"] += 1
            query.drop()
            return
        before = c.holder
        result = c.claim(request.station) if request.claim else c.release(request.station)
        query.reply(query.key_expr, ControlReply(result, c.holder).encode())
        query.drop()
        if c.holder != before:
            self._pending, self._last_seq = None, 0
            what = f"station {c.holder} has control" if c.holder else f"station {before} released control"
            self._note("control", what)
        elif result == "refused":
            self._note("control", f"station {request.station} refused control: {c.holder or 'nobody'} holds it "
                       "(or its liveliness token is missing)", "warn")

    def _command(self, station: str, payload: bytes) -> None:
        try:
            msg = CommandMessage.decode(payload)
        except HmmError:
            self.counts["malformed"] += 1
            return
        if station != self.control.holder:
            self.counts["observer_commands"] += 1
            return
        if msg.seq <= self._last_seq:
            self.counts["out_of_order"] += 1
            return
        self.counts["received"] += 1
        self._last_seq = self.echo_seq = msg.seq
        self._pending = msg

    # -- the Driver contract ------------------------------------------------------------------------------
    def poll(self, now_s: float, obs: Observation | None) -> OperatorCommand | None:
        if self._z is None:
            return None
        self._drain()
        c = self.control
        msg, self._pending = self._pending, None
        if c.estopped or not c.holder:  # nothing moves, the gripper included; said once, then nothing new
            if msg is None and self._blocked:
                return None
            self._blocked = True
            return stop_command(now_s)
        if msg is None:
            return None
        self._blocked = False
        self._last_command_s = msg.command.timestamp_s
        self._finished = self._finished or msg.finished
        age = self.clock() - msg.command.timestamp_s  # [s] input read -> now, end to end
        if age < 0:
            self.counts["clock_ahead"] += 1
            age = 0.0
        return dataclasses.replace(msg.command, timestamp_s=now_s - age, enable=c.gate(msg.command.enable))

    @property
    def health(self) -> Health:
        c = self.control
        if self._z is None:
            return Health(HealthState.DISCONNECTED, "not connected")
        if c.estopped:
            return Health(HealthState.FAULT, f"e-stop latched by station {c.estop_by}")
        if c.fault:
            return Health(HealthState.FAULT, c.fault)
        observers = len(c.present - {c.holder})
        if not c.holder:
            return Health(HealthState.DISCONNECTED, f"no station in control ({observers} observing)")
        if self.clock() - self._last_command_s > self.stale_after_s:
            return Health(HealthState.STALE, f"station {c.holder}: no command for over {self.stale_after_s:g} s")
        if not c.armed:
            return Health(HealthState.OK, f"station {c.holder}: release the dead-man to arm")
        return Health(HealthState.OK, f"station {c.holder} in control ({observers} observing)")

    @property
    def estopped(self) -> bool:
        return self.control.estopped

    @property
    def finished(self) -> bool:
        """The controlling station's driver finished (a scripted or replayed operator is done)."""
        return self._finished

    def send_feedback(self, feedback: Feedback) -> None:
        """Publish the loop's feedback for the stations (they hand it to their own drivers)."""
        self.publish("feedback", FeedbackMessage(feedback).encode())

    def counters(self) -> dict[str, int]:
        return {**self.counts, **self.control.counts}

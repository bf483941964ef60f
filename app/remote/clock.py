"""The station's estimate of the server clock: ``server_s = station_s + offset_s``.

An exchange on the ``clock`` queryable: the station sends its clock t0, the server answers with its clock ts,
the reply arrives at t1. If the link is symmetric, ``offset = ts - (t0 + t1) / 2`` with an error of at most
``(t1 - t0) / 2``. Of the last ``window`` exchanges the one with the shortest round trip is kept (least queueing,
least asymmetry), so one slow reply never moves the estimate. Exchanges repeat every ``interval_s`` without
blocking: :meth:`ClockSync.step` sends one, and collects its reply on a later call.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable

import zenoh

from app.core.errors import DriverError, HmmError
from app.core.remote.messages import ClockReply, ClockRequest


class ClockSync:
    """Clock-offset estimation over ``session``'s ``key`` queryable (see module docstring)."""

    def __init__(self, session: zenoh.Session, key: str, interval_s: float = 1.0, window: int = 16,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.session, self.key, self.interval_s, self.clock = session, key, interval_s, clock
        self.samples: deque[tuple[float, float]] = deque(maxlen=window)  # (round trip [s], offset [s])
        self._pending = None
        self._next_s = -math.inf

    @property
    def offset_s(self) -> float:
        """Server clock minus station clock [s] (NaN before the first exchange)."""
        return min(self.samples)[1] if self.samples else math.nan

    @property
    def round_trip_s(self) -> float:
        """The shortest round trip [s] of the window (NaN before the first exchange)."""
        return min(self.samples)[0] if self.samples else math.nan

    def to_server(self, station_s: float) -> float:
        """A station clock reading [s] on the server clock."""
        return station_s + self.offset_s

    def _ask(self) -> None:
        payload = ClockRequest(self.clock()).encode()
        self._pending = self.session.get(self.key, payload=payload, timeout=max(self.interval_s, 0.5), express=True,
                                         priority=zenoh.Priority.REAL_TIME)

    def _collect(self) -> bool:
        """Take the pending reply if it arrived; True when the exchange is over."""
        try:
            reply = self._pending.try_recv()
        except zenoh.ZError:  # the query ended without (another) reply
            self._pending = None
            return True
        if reply is None:
            return False
        arrived = self.clock()
        self._pending = None
        if reply.ok is not None:
            try:
                answer = ClockReply.decode(reply.ok.payload.to_bytes())
            except HmmError:
                return True
            round_trip = arrived - answer.station_s
            if 0 <= round_trip < 5.0:
                self.samples.append((round_trip, answer.server_s - (answer.station_s + arrived) / 2))
        return True

    def step(self) -> None:
        """Collect a reply that arrived, or send the next exchange when it is due; never blocks."""
        if self._pending is not None:
            self._collect()
        elif self.clock() >= self._next_s:
            self._next_s = self.clock() + self.interval_s
            self._ask()

    def synchronise(self, exchanges: int = 8, timeout_s: float = 5.0) -> None:
        """Run ``exchanges`` exchanges back to back (at start); DriverError if the server never answers."""
        deadline = self.clock() + timeout_s
        done = 0
        while done < exchanges and self.clock() < deadline:
            if self._pending is None:
                self._ask()
            while self._pending is not None and not self._collect():
                time.sleep(0.0002)
            done += 1
        if not self.samples:
            raise DriverError(f"the server did not answer the clock exchange on {self.key} within {timeout_s:g} s; "
                              "check that 'python main.py serve' runs with the same --remote-session")
        self._next_s = self.clock() + self.interval_s

"""Latency, jitter and loss on the command path (``--inject-delay MS --inject-jitter MS --inject-loss P``).

:class:`InjectedDriver` decorates any driver before the session connects it: each new command is lost with
probability ``loss``, else it arrives ``delay + U(-jitter, +jitter)`` seconds (never less than 0) after it was
polled, on the loop clock, from a seeded RNG (the session seed: reproducible). Of the commands that have
arrived the newest is delivered; one overtaken by a newer command is discarded, as a teleoperation link
would. The link extends the inner driver's ``stale_after_s`` by ``delay + jitter`` so delayed input still acts.
It forwards the rest of the Driver contract explicitly (health, e-stop, raw inputs, counters, feedback,
console keys); ``finished`` waits for the link to empty.

The loop measures the input-to-valve latency [s] once per tick, injected or not (``TickContext.latency_s``,
``/telemetry/latency/input_to_valve_s``, the metrics' ``input_to_valve_latency_s``).
"""

from __future__ import annotations

import heapq
from typing import Any

import numpy as np

from app.core.command import OperatorCommand
from app.core.config import SessionConfig
from app.core.errors import ConfigError
from app.core.feedback import Feedback
from app.core.observation import Observation
from drivers.base import Driver, Health


class InjectedDriver(Driver):
    """``inner`` behind a delaying, jittering, lossy link (see module docstring).

    Args:
        inner: the driver whose commands pass the link.
        delay_s, jitter_s: mean delay and jitter half-width [s]; loss: probability in [0, 1).
        seed: RNG seed.
    """

    def __init__(self, inner: Driver, delay_s: float = 0.0, jitter_s: float = 0.0, loss: float = 0.0,
                 seed: int = 0) -> None:
        if not (delay_s >= 0 and jitter_s >= 0 and 0 <= loss < 1):
            raise ConfigError(f"injection: need delay >= 0, jitter >= 0 [s] and 0 <= loss < 1; got {delay_s}, "
                              f"{jitter_s}, {loss}")
        self.inner, self.delay_s, self.jitter_s, self.loss = inner, delay_s, jitter_s, loss
        self.name = inner.name
        self.stale_after_s = inner.stale_after_s + delay_s + jitter_s
        self.console_keys = inner.console_keys
        self._rng = np.random.default_rng([seed, 0x1A7E])
        self._queue: list[tuple[float, int, OperatorCommand]] = []  # (arrival [s], sequence, command)
        self._sent = 0
        self._delivered = -1
        self._finish_seq: int | None = None
        self.newest: OperatorCommand | None = None  # the newest command the inner driver sent (not yet delayed)
        self.counts = {"sent": 0, "lost": 0, "overtaken": 0, "delivered": 0}

    # -- the Driver contract, forwarded ---------------------------------------------------------------------
    def connect(self) -> None:
        self.inner.connect()

    def disconnect(self) -> None:
        self.inner.disconnect()

    @property
    def health(self) -> Health:
        return self.inner.health

    @property
    def finished(self) -> bool:
        """The inner driver finished and everything it sent until then has left the link (a finished driver that
        keeps sending its idle command, like the scripted operator, still finishes)."""
        return (self.inner.finished and self._finish_seq is not None
                and all(seq >= self._finish_seq for _, seq, _ in self._queue))

    @property
    def estopped(self) -> bool:
        return self.inner.estopped

    def raw_state(self) -> dict[str, float]:
        return self.inner.raw_state()

    def counters(self) -> dict[str, int]:
        return self.inner.counters()

    def send_feedback(self, feedback: Feedback) -> None:
        self.inner.send_feedback(feedback)

    def feedback_state(self) -> dict[str, float]:
        return self.inner.feedback_state()

    def on_console_keys(self, pressed: frozenset[str]) -> None:
        self.inner.on_console_keys(pressed)

    # -- the link -------------------------------------------------------------------------------------------
    def poll(self, now_s: float, obs: Observation | None) -> OperatorCommand | None:
        cmd = self.inner.poll(now_s, obs)
        if cmd is not None:
            self.newest = cmd
            self.counts["sent"] += 1
            if self.loss and self._rng.random() < self.loss:
                self.counts["lost"] += 1
            else:
                jitter = self._rng.uniform(-self.jitter_s, self.jitter_s) if self.jitter_s else 0.0
                heapq.heappush(self._queue, (now_s + max(0.0, self.delay_s + jitter), self._sent, cmd))
            self._sent += 1
        if self._finish_seq is None and self.inner.finished:
            self._finish_seq = self._sent  # commands numbered below this were sent before the driver finished
        newest: tuple[int, OperatorCommand] | None = None
        while self._queue and self._queue[0][0] <= now_s + 1e-9:
            _, seq, arrived = heapq.heappop(self._queue)
            if seq < self._delivered or (newest is not None and seq < newest[0]):
                self.counts["overtaken"] += 1
                continue
            if newest is not None:
                self.counts["overtaken"] += 1
            newest = (seq, arrived)
        if newest is None:
            return None
        self._delivered = newest[0]
        self.counts["delivered"] += 1
        return newest[1]

    def metrics(self) -> dict[str, Any]:
        """The link's settings and counts, for the session's metrics (``injection``)."""
        return {"injection": {"delay_s": self.delay_s, "jitter_s": self.jitter_s, "loss": self.loss,
                              **self.counts}}


def inject(driver: Driver, cfg: SessionConfig) -> InjectedDriver | None:
    """``driver`` behind the link ``cfg`` asks for (``--inject-*`` flags, [ms]), or None when it asks for none."""
    link = cfg.injection
    if not link.active:
        return None
    return InjectedDriver(driver, link.delay_ms / 1e3, link.jitter_ms / 1e3, link.loss, cfg.seed)

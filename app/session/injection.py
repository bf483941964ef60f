"""Latency, jitter and loss on the command path (``--inject-delay MS --inject-jitter MS --inject-loss P``),
and the measured input-to-valve latency every session records.

:class:`InjectedDriver` wraps any driver: each new command is lost with probability ``loss``, else it
arrives ``delay + U(-jitter, +jitter)`` seconds (never less than 0) after it was polled, on the loop
clock, from a seeded RNG (the session seed: reproducible). Of the commands that have arrived the newest
is delivered; one overtaken by a newer command is discarded, as a teleoperation link would. The wrapper
extends the inner driver's ``stale_after_s`` by ``delay + jitter`` so delayed input still acts.

:class:`LatencyHook` summarises the input-to-valve latency [s] the loop records each tick as
``/telemetry/latency/input_to_valve_s`` (the tick's start, when the command reaches the actuators, minus
the command's timestamp, when its input was read) over the ticks with the dead-man held, for the metrics.
"""

from __future__ import annotations

import heapq
from typing import TYPE_CHECKING, Any

import numpy as np

from app.core.command import OperatorCommand
from app.core.errors import ConfigError
from app.core.observation import Observation
from app.session.hooks import SessionHook, TickRecord
from drivers.base import Driver, Health

if TYPE_CHECKING:
    from app.session.loop import Session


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
        self._rng = np.random.default_rng([seed, 0x1A7E])
        self._queue: list[tuple[float, int, OperatorCommand]] = []  # (arrival [s], sequence, command)
        self._sent = 0
        self._delivered = -1
        self.counts = {"sent": 0, "lost": 0, "overtaken": 0, "delivered": 0}

    def __getattr__(self, name: str) -> Any:  # estopped, finished, ... of the inner driver
        return getattr(self.inner, name)

    @property
    def finished(self) -> bool:
        """The inner driver finished and nothing is left on the link."""
        return bool(getattr(self.inner, "finished", False)) and not self._queue

    def connect(self) -> None:
        self.inner.connect()

    def disconnect(self) -> None:
        self.inner.disconnect()

    @property
    def health(self) -> Health:
        return self.inner.health

    def poll(self, now_s: float, obs: Observation | None) -> OperatorCommand | None:
        cmd = self.inner.poll(now_s, obs)
        if cmd is not None:
            self.counts["sent"] += 1
            if self.loss and self._rng.random() < self.loss:
                self.counts["lost"] += 1
            else:
                jitter = self._rng.uniform(-self.jitter_s, self.jitter_s) if self.jitter_s else 0.0
                heapq.heappush(self._queue, (now_s + max(0.0, self.delay_s + jitter), self._sent, cmd))
            self._sent += 1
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


class InjectionHook(SessionHook):
    """Puts the session's driver behind an :class:`InjectedDriver` before the first tick."""

    def __init__(self, delay_s: float, jitter_s: float, loss: float) -> None:
        self.delay_s, self.jitter_s, self.loss = delay_s, jitter_s, loss
        self.link: InjectedDriver | None = None

    def on_start(self, session: Session) -> None:
        self.link = InjectedDriver(session.driver, self.delay_s, self.jitter_s, self.loss, session.cfg.seed)
        session.driver = self.link  # already connected: the session disconnects it through the wrapper

    def metrics(self) -> dict[str, object]:
        counts = dict(self.link.counts) if self.link is not None else {}
        return {"injection": {"delay_s": self.delay_s, "jitter_s": self.jitter_s, "loss": self.loss, **counts}}


class LatencyHook(SessionHook):
    """Input-to-valve latency [s] statistics over the enabled ticks (see module docstring)."""

    def __init__(self) -> None:
        self.value = 0.0
        self._enabled: list[float] = []

    def after_tick(self, session: Session, tick: TickRecord) -> None:
        self.value = (tick.time_s - session.cfg.loop_dt_s) - tick.command.timestamp_s
        if tick.command.enable:
            self._enabled.append(self.value)

    def metrics(self) -> dict[str, object]:
        lat = np.asarray(self._enabled)
        if not lat.size:
            return {"input_to_valve_latency_s": None}
        return {"input_to_valve_latency_s": {"mean": float(lat.mean()), "p50": float(np.percentile(lat, 50)),
                                             "p95": float(np.percentile(lat, 95)), "max": float(lat.max())}}

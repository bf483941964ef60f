"""Session hooks: per-tick observers the loop calls in a fixed order (grasping, cameras, lights, extra
recording, ...), so features attach to the loop without editing its body.

A hook must not advance time or read operator input; it sees the session and this tick's record.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from app.control.safety import SafetyResult
from app.core.command import OperatorCommand
from app.core.observation import Observation

if TYPE_CHECKING:
    from app.session.loop import Session


@dataclass(frozen=True)
class TickRecord:
    """What happened in one control tick.

    Attributes:
        time_s: loop time [s] at the end of the tick.
        command: the command the loop acted on (the stop command when none was valid).
        twist: commanded tool twist in world axes after scaling, shape (6,) [m/s, rad/s].
        safety: the safety layer's result (joint velocities sent, limiter, severity).
        candidate: the resolver's chosen candidate (-1 if none).
        observation: the state measured after the physics steps.
    """

    time_s: float
    command: OperatorCommand
    twist: np.ndarray
    safety: SafetyResult
    candidate: int
    observation: Observation


class SessionHook:
    """Base class of loop hooks; every method is optional."""

    def on_start(self, session: Session) -> None:
        """Called once after the session is built, before the first tick."""

    def after_tick(self, session: Session, tick: TickRecord) -> None:
        """Called after each control tick (after sensing, before recording)."""

    def scalars(self) -> dict[str, np.ndarray]:
        """Per-tick scalar telemetry to record (entity path -> 1-D array); same keys every tick."""
        return {}

    def metrics(self) -> dict[str, object]:
        """Entries merged into the session's metrics dictionary."""
        return {}

    def on_close(self, session: Session) -> None:
        """Called once when the session closes."""

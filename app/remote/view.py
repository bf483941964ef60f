"""What the station knows of the session: the newest state, the camera frames, the events, and the latency
figures measured end to end (command round trip, input-to-valve latency, video age), for the console, the
headless status line and the benchmark."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from app.core.feedback import Feedback
from app.core.remote.messages import EventMessage, FrameMessage
from app.core.remote.state import StateMessage


@dataclass
class Shown:
    """The newest frame of one camera: JPEG, capture loop time [s], age [s] on arrival, frames received."""

    jpeg: bytes = b""
    time_s: float = math.nan
    age_s: float = math.nan
    frames: int = 0


@dataclass
class StationView:
    """The station's picture of the session (see module docstring); ``window`` samples per latency figure."""

    window: int = 2000
    state: StateMessage | None = None
    feedback: Feedback | None = None
    cameras: dict[str, Shown] = field(default_factory=dict)
    events: deque[EventMessage] = field(default_factory=lambda: deque(maxlen=200))
    states: int = 0

    def __post_init__(self) -> None:
        self.round_trip_s: deque[float] = deque(maxlen=self.window)  # command sent -> echoed in state [s]
        self.input_to_valve_s: deque[float] = deque(maxlen=self.window)  # server-measured, end to end [s]
        self.video_age_s: deque[float] = deque(maxlen=self.window)  # capture -> shown here [s]
        self._sent: dict[int, float] = {}  # command seq -> station clock when sent [s]
        self._echo = 0

    def sent(self, seq: int, station_s: float) -> None:
        """Command ``seq`` left at ``station_s`` [s]."""
        self._sent[seq] = station_s
        if len(self._sent) > 4096:
            for old in sorted(self._sent)[:2048]:
                del self._sent[old]

    def take_state(self, state: StateMessage, station_s: float) -> None:
        """A state arrived at ``station_s`` [s] (station clock)."""
        self.state, self.states = state, self.states + 1
        if state.echo_seq != self._echo:
            self._echo = state.echo_seq
            sent = self._sent.pop(state.echo_seq, None)
            if sent is not None:
                self.round_trip_s.append(station_s - sent)
            if state.enable and math.isfinite(state.command_age_s):
                self.input_to_valve_s.append(state.command_age_s)

    def take_frame(self, camera: str, frame: FrameMessage, server_now_s: float) -> None:
        """A frame of ``camera`` arrived; ``server_now_s``: the station's clock on the server clock [s]."""
        shown = self.cameras.setdefault(camera, Shown())
        age = server_now_s - frame.clock_s
        shown.jpeg, shown.time_s, shown.age_s, shown.frames = frame.jpeg, frame.time_s, age, shown.frames + 1
        if math.isfinite(age):
            self.video_age_s.append(age)

    @staticmethod
    def percentiles(samples: deque[float]) -> dict[str, float | None]:
        """p50, p99 and max [s] of ``samples`` (None when empty)."""
        if not samples:
            return {"p50": None, "p99": None, "max": None, "n": 0}
        a = np.asarray(samples)
        return {"p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99)), "max": float(a.max()),
                "n": int(a.size)}

    def summary(self) -> dict[str, object]:
        """Latency statistics [s] and counts, for the station's report and the benchmark."""
        return {"states": self.states, "frames": {n: s.frames for n, s in self.cameras.items()},
                "round_trip_s": self.percentiles(self.round_trip_s),
                "input_to_valve_s": self.percentiles(self.input_to_valve_s),
                "video_age_s": self.percentiles(self.video_age_s)}

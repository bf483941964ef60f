"""Where a session's telemetry goes: the :class:`TelemetrySink` contract, a :class:`NullSink` for sessions
without a recording, and :class:`RecordingSink`, which puts one tick's scalars into one row of a
:class:`~app.recording.recorder.Recorder`.

Hooks and loop stages log through the sink they are handed and never test whether a recording exists.
Per-tick scalars (``scalars``) land in the tick's row, which the loop ends with ``end_tick``; everything
else (events, text, images, poses, shapes) is logged at once on its own timestamp. The loop's own
``/telemetry/*`` schema is :mod:`app.session.schema`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Protocol

import numpy as np

from app.recording.process import RecorderProcess
from app.recording.recorder import Recorder
from worlds.primitives import Shape

WRITER_CHECK_S = 0.002  # [s] longest wait of RecordingSink.problem


class TelemetrySink(Protocol):
    """What hooks and loop stages may log (the Recorder's logging methods, plus the tick's scalar row)."""

    def scalars(self, values: Mapping[str, np.ndarray]) -> None:
        """Add per-tick scalars (entity path -> 1-D array, same keys every tick) to this tick's row."""

    def event(self, time_s: float, kind: str, text: str, level: str = "info") -> None:
        """Log an event on ``/events`` at ``time_s`` [s]."""

    def text(self, path: str, time_s: float, text: str, rgb: tuple[int, int, int] | None = None,
             level: str = "info") -> None:
        """Log a coloured text line on ``path`` at ``time_s`` [s]."""

    def image(self, path: str, time_s: float, jpeg: bytes) -> None:
        """Log a JPEG image on ``path`` at its capture time ``time_s`` [s]."""

    def video_frame(self, path: str, time_s: float, rgb: np.ndarray, codec: str = "av1") -> None:
        """Encode an RGB frame (H, W, 3) uint8 into the video (h264, av1) on ``path`` at capture time ``time_s`` [s]."""

    def pinhole(self, path: str, width: int, height: int, focal_px: float) -> None:
        """Log a camera's intrinsics (static): image size [px] and focal length [px]."""

    def pose(self, path: str, time_s: float | None, translation: np.ndarray, rotation: np.ndarray) -> None:
        """Log an entity's pose: translation [m] (3,), rotation (3, 3); static when ``time_s`` is None."""

    def strip(self, path: str, time_s: float, points: np.ndarray, rgb: tuple[int, int, int]) -> None:
        """Log a 3D polyline, points (N, 3) [m], at ``time_s`` [s]."""

    def static_shapes(self, path: str, shapes: Sequence[Shape]) -> None:
        """Log a body's primitive shapes (body frame) once."""

    def body_pose(self, path: str, time_s: float | None, position: Sequence[float],
                  quaternion: Sequence[float]) -> None:
        """Log a world body's pose, position [m] (3,), xyzw quaternion (4,); static when ``time_s`` is None."""

    def arm_pose(self, time_s: float, q: np.ndarray, finger_travel_m: float) -> None:
        """Record the arm at chain angles ``q`` [rad] (n,) and finger travel [m] at ``time_s`` [s] (outside ticks)."""
        ...

    def static_text(self, path: str, text: str) -> None:
        """Log a static Markdown document at ``path``."""
        ...

    def state_series(self, path: str, names: Sequence[str], colours: Sequence[tuple[int, int, int]]) -> None:
        """Declare the scalar at ``path`` an index into the named, coloured states ``names``."""
        ...

    def camera_layout(self, cameras: Sequence[str]) -> None:
        """Replace the recording's review layout with the default one showing the cameras ``cameras``."""

    def set_rate(self, record_hz: float, loop_hz: float) -> None:
        """Keep the per-tick rows at ``record_hz`` [Hz] instead of every tick of ``loop_hz`` [Hz]."""

    def live_viewer(self, executable: str) -> None:
        """Also stream to a live viewer (before the first tick)."""


class NullSink:
    """A sink that keeps nothing (sessions without ``--record``)."""

    def scalars(self, values: Mapping[str, np.ndarray]) -> None:
        return None

    def event(self, time_s: float, kind: str, text: str, level: str = "info") -> None:
        return None

    def text(self, path: str, time_s: float, text: str, rgb: tuple[int, int, int] | None = None,
             level: str = "info") -> None:
        return None

    def image(self, path: str, time_s: float, jpeg: bytes) -> None:
        return None

    def video_frame(self, path: str, time_s: float, rgb: np.ndarray, codec: str = "av1") -> None:
        return None

    def pinhole(self, path: str, width: int, height: int, focal_px: float) -> None:
        return None

    def pose(self, path: str, time_s: float | None, translation: np.ndarray, rotation: np.ndarray) -> None:
        return None

    def strip(self, path: str, time_s: float, points: np.ndarray, rgb: tuple[int, int, int]) -> None:
        return None

    def static_shapes(self, path: str, shapes: Sequence[Shape]) -> None:
        return None

    def body_pose(self, path: str, time_s: float | None, position: Sequence[float],
                  quaternion: Sequence[float]) -> None:
        return None

    def camera_layout(self, cameras: Sequence[str]) -> None:
        return None

    def set_rate(self, record_hz: float, loop_hz: float) -> None:
        return None

    def arm_pose(self, time_s: float, q: np.ndarray, finger_travel_m: float) -> None:
        return None

    def static_text(self, path: str, text: str) -> None:
        return None

    def state_series(self, path: str, names: Sequence[str], colours: Sequence[tuple[int, int, int]]) -> None:
        return None

    def live_viewer(self, executable: str) -> None:
        return None

    def end_tick(self, time_s: float, q: np.ndarray, finger_travel_m: float) -> None:
        """Discard the tick's row (the loop ends every tick with this)."""
        return None

    def problem(self) -> str | None:
        """Nothing can fail."""
        return None

    def close(self) -> None:
        """Nothing to finish."""
        return None


class RecordingSink:
    """A sink writing into ``recorder`` (a Recorder, or a :class:`~app.recording.process.RecorderProcess` running
    one in its own process); each method forwards to the Recorder method of the same name, and :meth:`end_tick`
    writes the scalars gathered since the last tick as one row with the arm's joint values."""

    def __init__(self, recorder: Recorder | RecorderProcess) -> None:
        self.recorder = recorder
        self._row: dict[str, np.ndarray] = {}

    def _joints(self, q: np.ndarray, finger_travel_m: float) -> np.ndarray:
        """The animated joints' values: the chain's angles [rad] (n,), then every finger at ``finger_travel_m`` [m]."""
        joints = np.empty(len(q) + self.recorder.n_fingers)
        joints[:len(q)] = q
        joints[len(q):] = finger_travel_m
        return joints

    def scalars(self, values: Mapping[str, np.ndarray]) -> None:
        self._row.update(values)

    def event(self, time_s: float, kind: str, text: str, level: str = "info") -> None:
        self.recorder.event(time_s, kind, text, level)

    def text(self, path: str, time_s: float, text: str, rgb: tuple[int, int, int] | None = None,
             level: str = "info") -> None:
        self.recorder.text(path, time_s, text, rgb, level)

    def image(self, path: str, time_s: float, jpeg: bytes) -> None:
        self.recorder.image(path, time_s, jpeg)

    def video_frame(self, path: str, time_s: float, rgb: np.ndarray, codec: str = "av1") -> None:
        self.recorder.video_frame(path, time_s, rgb, codec)

    def pinhole(self, path: str, width: int, height: int, focal_px: float) -> None:
        self.recorder.pinhole(path, width, height, focal_px)

    def pose(self, path: str, time_s: float | None, translation: np.ndarray, rotation: np.ndarray) -> None:
        self.recorder.pose(path, time_s, translation, rotation)

    def strip(self, path: str, time_s: float, points: np.ndarray, rgb: tuple[int, int, int]) -> None:
        self.recorder.strip(path, time_s, points, rgb)

    def static_shapes(self, path: str, shapes: Sequence[Shape]) -> None:
        self.recorder.static_shapes(path, shapes)

    def arm_pose(self, time_s: float, q: np.ndarray, finger_travel_m: float) -> None:
        self.recorder.arm_pose(time_s, self._joints(q, finger_travel_m))

    def static_text(self, path: str, text: str) -> None:
        self.recorder.static_text(path, text)

    def state_series(self, path: str, names: Sequence[str], colours: Sequence[tuple[int, int, int]]) -> None:
        self.recorder.state_series(path, names, colours)

    def body_pose(self, path: str, time_s: float | None, position: Sequence[float],
                  quaternion: Sequence[float]) -> None:
        self.recorder.body_pose(path, time_s, position, quaternion)

    def camera_layout(self, cameras: Sequence[str]) -> None:
        self.recorder.camera_layout(cameras)

    def set_rate(self, record_hz: float, loop_hz: float) -> None:
        self.recorder.set_rate(record_hz, loop_hz)

    def live_viewer(self, executable: str) -> None:
        self.recorder.live_viewer(executable)

    def end_tick(self, time_s: float, q: np.ndarray, finger_travel_m: float) -> None:
        """Write this tick's row: the chain's joint angles [rad] (n,), every finger at ``finger_travel_m`` [m],
        and the scalars gathered since the last tick."""
        row, self._row = self._row, {}
        self.recorder.tick(time_s, self._joints(q, finger_travel_m), row)

    def problem(self) -> str | None:
        """Why the recording file stopped being written (Rerun's file writer ends on a write error and only logs
        it), or None while it is healthy. Waits at most a few milliseconds."""
        return self.recorder.problem(WRITER_CHECK_S)

    def close(self) -> None:
        """Finish the recording file."""
        self.recorder.close()

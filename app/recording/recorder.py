"""Rerun recording of a session: the animated URDF arm, world bodies, cameras, per-tick telemetry and events on
``sim_time`` (schema and what a reviewer sees: docs/recording.md).

Per-tick values are kept in a block (:class:`~app.recording.columns.TelemetryBlock`): every series as a column
of a few wide entities, the arm's joints and the moving world bodies' poses beside them. Once per
``flush_interval_s`` of simulated time (0.06 s) the block goes out as record batches (one per entity) and is
handed to the file writer; the loop waits for the writer only when the block's first row is almost 0.1 s old
(by then it is mostly written), so a SIGKILL loses under 0.1 s of data and the loop pays a few Rerun calls per
block instead of several per tick. At the first tick the review layout of what the
recording holds is sent (:mod:`app.recording.blueprint`), framed on the arm, the world bodies and the cameras;
at close the final one (every series, the session's length).
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from rerun.chunk import Chunk
from rerun.components import ScalarBatch

from app.core.errors import ConfigError
from app.recording.arm import log_arm
from app.recording.arm_columns import ArmColumns
from app.recording.blueprint import default_blueprint, review_blueprint
from app.recording.columns import TelemetryBlock
from app.recording.content import LAYOUT_PROPERTY, ContentTracker, ReviewContent
from app.recording.series import StateSeries, legible, state_entity
from app.recording.urdf_kinematics import JointKinematics
from app.recording.video import VideoStreams
from app.recording.world_shapes import shape_archetypes
from app.recording.writer import FileWriter

if TYPE_CHECKING:
    from worlds.primitives import Shape

__all__ = ["ARM_ENTITY", "JointKinematics", "Recorder", "default_blueprint"]

ARM_ENTITY = "/arm/joint_transforms"  # /arm/joint_transforms/<joint>[/q]: origin and motion of each joint
SYNC_TIMEOUT_S = 0.05  # [s] wall time a periodic flush may wait for the file writer
CRASH_WINDOW_S = 0.1  # [s] most simulated time a SIGKILL may lose
SCALARS_DESCRIPTOR = rr.Scalars.descriptor_scalars()
LEVELS = {"info": rr.TextLogLevel.INFO, "warn": rr.TextLogLevel.WARN, "error": rr.TextLogLevel.ERROR}


def record_every(record_hz: float, loop_hz: float) -> int:
    """Ticks per recorded row for ``--record-hz`` ``record_hz`` [Hz] at the loop rate ``loop_hz`` [Hz]; a
    ConfigError unless it divides the loop rate."""
    ratio = loop_hz / record_hz if record_hz > 0 else 0.0
    if ratio < 1 or abs(ratio - round(ratio)) > 1e-9:
        raise ConfigError(f"--record-hz {record_hz:g} must divide the loop rate {loop_hz:g} Hz "
                          "(e.g. 100, 50, 25, 20 or 10 at 100 Hz)")
    return round(ratio)


class Recorder:
    """Writes one .rrd file.

    Args:
        path: output .rrd path (parent folders are created).
        urdf_path: the arm's URDF: its visual geometry is logged (:mod:`app.recording.arm`), animated per tick.
        joint_names: chain joint names (their transforms are logged from the joint angles).
        finger_joints: gripper joint names animated from the finger travel [m].
        flush_every: most ticks buffered before a batch is sent.
        flush_interval_s: most simulated time [s] buffered before a block is sent. A block is handed to the file
            writer at once and waited for only once its first row is ``CRASH_WINDOW_S`` old (0.1 s), so a killed
            session loses under 0.1 s and the writer has a few ticks to finish (a waited flush costs ~0.6 ms
            of thread hand-offs in Rerun, much more on a loaded machine).
        crash_window_s: most simulated time [s] of rows not yet known to be in the file (what a SIGKILL of
            this process may lose; default ``CRASH_WINDOW_S``).
        write_footer: end the file with Rerun's footer, an index of every chunk. Rerun keeps that index in
            memory while recording (~3 KB per chunk, ~12 chunks per 0.06 s block: RSS grows ~35 MB per simulated
            minute), so sessions that compact their recording at the end (compaction writes the footer) leave it
            out.
    """

    def __init__(self, path: Path, urdf_path: Path, joint_names: list[str], finger_joints: list[str],
                 flush_every: int = 20, application_id: str = "hmm_teleop", flush_interval_s: float = 0.06,
                 write_footer: bool = True, crash_window_s: float = CRASH_WINDOW_S) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self.crash_window_s = crash_window_s
        # Rerun's batcher would hold chunks for up to 200 ms of wall time (seconds of simulated time in a fast
        # headless run); ours are already blocks of ticks, so hand them to the file sink within 8 ms
        self.rec = rr.RecordingStream(application_id, batcher_config=rr.ChunkBatcherConfig.LOW_LATENCY())
        self.rec.save(path, default_blueprint=default_blueprint(), write_footer=write_footer)
        self._urdf_path = urdf_path
        self._log_arm()
        self.joint_names = list(joint_names)
        self._animated = joint_names + finger_joints  # the joints of tick()'s joint values, in order
        self._kinematics = JointKinematics(self.arm.tree, self._animated)
        self.contents = ContentTracker(self.arm.tree, self._animated, joint_names)
        self.n_fingers = len(finger_joints)
        self.flush_every = flush_every
        self.flush_interval_s = flush_interval_s
        self.record_every = 1  # keep one tick in this many (set_rate)
        self._ticks_seen = 0
        # the arm, series and body poses of the ticks not yet sent
        arm = ArmColumns(self._kinematics, self._animated, ARM_ENTITY)
        still = [j.name for j in self.arm.tree.joints() if j.name not in self._animated]  # e.g. the tool frame
        held = ArmColumns(JointKinematics(self.arm.tree, still), still, ARM_ENTITY).static() if still else []
        self._arm_frames = [*arm.frames(), *held]  # the joints' static transforms (origins, links, fixed joints)
        self._log_arm_frames()
        self._block = TelemetryBlock(flush_every, arm, self.contents.widths)  # the layout's widths, filled by it
        self._poses: dict[float, dict[str, tuple[float, ...]]] = {}  # time [s] -> moving bodies' poses not yet kept
        self._bands: dict[str, list[tuple[float, np.ndarray]]] = defaultdict(list)  # state bands not yet sent
        self._last_s = -np.inf  # [s] time of the last tick kept
        self._sent_s = -np.inf  # [s] time of the last tick sent and flushed to the file
        self.writer = FileWriter(self.rec, path, flush_interval_s)
        self._unsynced_from: float | None = None  # [s] first row handed to the file writer and not waited for
        self._states = self.contents.states  # state-index entities, declared before the first tick
        self._state_now: dict[str, tuple[int, float]] = {}  # state entity -> (index, since [s])
        self.videos: VideoStreams | None = None  # camera encoders, from the first video frame on

    def _log_arm(self) -> None:
        self.rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self.arm = log_arm(self.rec, self._urdf_path)

    def _log_arm_frames(self) -> None:
        for entity, fields in self._arm_frames:
            self.rec.log(entity, rr.Transform3D.from_fields(**fields), static=True)

    def tick(self, time_s: float, joint_values: np.ndarray, values: dict[str, np.ndarray]) -> None:
        """Write one control tick: arm joint values (chain [rad] then fingers [m]) and scalar telemetry.

        Each value is a 1-D array of scalars whose length is fixed per key; keys may come and go.
        With :meth:`set_rate` only one tick in ``record_every`` is kept.
        """
        self._ticks_seen += 1
        since = self._unsynced_from  # the first row not known to be in the file
        if since is not None and time_s - since >= self.crash_window_s - (time_s - self._last_s) - 1e-9:
            self.writer.sync(SYNC_TIMEOUT_S)  # the block sent a few ticks ago reaches the file (mostly it has by now)
            self._unsynced_from = None
        for key in self._states.keys() & values.keys():  # every tick, thinned or not: changes are rare
            self._state_change(key, time_s, int(values[key][0]))
        if (self._ticks_seen - 1) % self.record_every:
            return
        self.contents.add_peaks(values)
        self._add(time_s, joint_values, values)
        if self.contents.framing is None:
            self._send_layout(self.review_content(joint_values))
        self._last_s = time_s
        if self._block.full or time_s - self._sent_s >= self.flush_interval_s - 1e-9:
            self._sent_s = time_s
            if self._unsynced_from is None:
                self._unsynced_from = self._block.start_s
            self.flush()
            self.writer.sync(0.0)  # to the file writer now; waited for only when the crash window requires it

    def arm_pose(self, time_s: float, joint_values: np.ndarray) -> None:
        """Buffer the arm's joint values (chain [rad] then fingers [m]) at ``time_s`` [s] without telemetry,
        e.g. the start state, so the arm stands where it starts from t = 0 (before the first tick)."""
        self._add(time_s, joint_values, {})

    def _add(self, time_s: float, joint_values: np.ndarray | None, values: dict[str, np.ndarray]) -> None:
        """Write a row at ``time_s`` [s] with the body poses given for that time (poses given for an earlier time
        get rows of their own first)."""
        poses = self._poses
        if poses and (len(poses) > 1 or time_s not in poses):  # rare: poses given outside a tick (the start)
            for t in [t for t in poses if t != time_s]:
                self._block.add(t, None, {}, poses.pop(t))
        self._block.add(time_s, joint_values, values, poses.pop(time_s, None) if poses else None)

    def _state_change(self, key: str, time_s: float, index: int) -> None:
        """Record the bands of the state index ``key`` (:func:`~app.recording.series.state_entity`) where it
        changes: one value per state, the state's index while in it and NaN otherwise. A change at t writes
        the old band's end and the new band's start at t, then the old band's gap 1 ns later (two rows per
        change instead of one per tick); :meth:`close` ends the last band."""
        now = self._state_now.get(key)
        if now is not None and now[0] == index:
            return
        levels = np.arange(len(self._states[key].names), dtype=float)
        start = np.where(levels == index, levels, np.nan)
        end = start.copy() if now is None else np.where(levels == now[0], levels, start)
        band = self._bands[state_entity(key)]
        band += [(time_s, end), (time_s + 1e-9, start)]
        self.contents.widths.setdefault(state_entity(key), len(levels))
        self._state_now[key] = (index, time_s)

    def _end_states(self) -> None:
        """End every state band at the last tick (its start is already recorded)."""
        for key, (index, since_s) in self._state_now.items():
            if self._last_s > since_s + 1e-9:
                levels = np.arange(len(self._states[key].names), dtype=float)
                self._bands[state_entity(key)].append((self._last_s, np.where(levels == index, levels, np.nan)))
        self._state_now.clear()

    def _send_bands(self) -> None:
        """Send the state bands' rows (Scalars, a few per change)."""
        for path, rows in self._bands.items():
            values = np.vstack([v for _, v in rows])  # (T, k): one row of k scalars per change
            column = rr.ComponentColumn(SCALARS_DESCRIPTOR, ScalarBatch(values.ravel()),
                                        lengths=np.full(values.shape[0], values.shape[1]))
            self.rec.send_columns(path, indexes=[rr.TimeColumn("sim_time", duration=[t for t, _ in rows])],
                                  columns=[column])
        self._bands.clear()

    def set_rate(self, record_hz: float, loop_hz: float) -> None:
        """Record the per-tick telemetry and the arm's animation at ``record_hz`` [Hz] instead of every tick
        (``--record-hz``: smaller files; events, images and lights changes are still logged as they happen)."""
        self.record_every = record_every(record_hz, loop_hz)

    def state_series(self, path: str, names: Sequence[str], colours: Sequence[tuple[int, int, int]]) -> None:
        """Declare that the scalar at ``path`` is an index into the states ``names`` (with ``colours``): its
        plot shows one named, coloured band per state (:func:`~app.recording.series.state_entity`). Call
        before the first tick."""
        self._states[path] = StateSeries(tuple(names), tuple(legible(c) for c in colours))

    # -- logged as they happen ----------------------------------------------------------------------------
    def event(self, time_s: float, kind: str, text: str, level: str = "info") -> None:
        """Log an event (grasp, overload, limiter change, ...) at ``time_s`` [s] on ``/events``; its text reads
        ``<time> s [<kind>] <text>``."""
        self.rec.set_time("sim_time", duration=time_s)
        self.rec.log("/events", rr.TextLog(f"{time_s:7.2f} s  [{kind}] {text}", level=LEVELS[level]))

    def static_text(self, path: str, text: str) -> None:
        """Log a static markdown document (e.g. the world's description)."""
        self.rec.log(path, rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN), static=True)

    def text(self, path: str, time_s: float, text: str, rgb: tuple[int, int, int] | None = None,
             level: str = "info") -> None:
        """Log a coloured text line (e.g. a light changing state) on ``path`` at ``time_s`` [s]."""
        self.rec.set_time("sim_time", duration=time_s)
        self.rec.log(path, rr.TextLog(text, level=LEVELS[level], color=rgb))

    def image(self, path: str, time_s: float, jpeg: bytes) -> None:
        """Log one JPEG camera image on ``path`` at its capture time ``time_s`` [s]."""
        self.rec.set_time("sim_time", duration=time_s)
        self.rec.log(path, rr.EncodedImage(contents=jpeg, media_type="image/jpeg"))

    def video_frame(self, path: str, time_s: float, rgb: np.ndarray, codec: str = "av1") -> None:
        """Encode one RGB camera frame (H, W, 3) uint8 into the ``VideoStream`` on ``path`` (``codec``: h264 or av1)
        at its capture time ``time_s`` [s] (:mod:`app.recording.video`; each stream opens at its first frame)."""
        if self.videos is None:
            self.videos = VideoStreams(self.rec)
        self.videos.frame(path, time_s, rgb, codec)

    def pinhole(self, path: str, width: int, height: int, focal_px: float) -> None:
        """Log a camera's intrinsics (static) on its image entity ``/cameras/<name>/image``; OpenGL axes
        (x right, y up, z back). The camera gets a view of its own in the layout."""
        self.rec.log(path, rr.Pinhole(width=width, height=height, focal_length=float(focal_px),
                                      camera_xyz=rr.ViewCoordinates.RUB, image_plane_distance=0.3), static=True)
        self.contents.add_camera(path.removeprefix("/cameras/").removesuffix("/image"))

    def pose(self, path: str, time_s: float | None, translation: np.ndarray, rotation: np.ndarray) -> None:
        """Log an entity's pose in the world: translation [m] (3,), rotation (3, 3); static when time_s is None."""
        if time_s is not None:
            self.rec.set_time("sim_time", duration=time_s)
        self.rec.log(path, rr.Transform3D(translation=translation, mat3x3=rotation), static=time_s is None)
        if self.contents.framing is None and path.startswith("/cameras/"):
            self.contents.eyes.append(np.asarray(translation, dtype=float))

    def strip(self, path: str, time_s: float, points: np.ndarray, rgb: tuple[int, int, int]) -> None:
        """Log a 3D polyline (points (N, 3) [m]) at ``time_s`` [s], e.g. one segment of the tool path."""
        self.rec.set_time("sim_time", duration=time_s)
        self.rec.log(path, rr.LineStrips3D([points], colors=[rgb], radii=[0.006]))

    def scalar(self, path: str, time_s: float, values: np.ndarray) -> None:
        """Log one row of scalars at ``time_s`` [s] for values that are not recorded every tick."""
        self.rec.set_time("sim_time", duration=time_s)
        self.rec.log(path, rr.Scalars(values))

    # -- layout -------------------------------------------------------------------------------------------
    def layout(self, blueprint: rrb.Blueprint) -> None:
        """Replace the recording's saved layout (e.g. once the session knows its cameras)."""
        self.rec.send_blueprint(blueprint, make_active=True, make_default=True)

    def camera_layout(self, cameras: Sequence[str]) -> None:
        """Replace the saved layout with the default one showing the cameras named ``cameras``."""
        self.layout(default_blueprint(tuple(cameras)))

    def review_content(self, joint_values: np.ndarray | None = None, duration_s: float | None = None) -> ReviewContent:
        """What the recording holds so far, for the layout (:meth:`ContentTracker.content`)."""
        return self.contents.content(joint_values, duration_s)

    def _send_layout(self, content: ReviewContent) -> None:
        """Send the review layout of ``content`` and store the content (a recording property) for repair and
        compaction, which keep only this layout (several would leave the viewer choosing one at random)."""
        self.layout(review_blueprint(content))
        self.rec.send_property(LAYOUT_PROPERTY, rr.AnyValues(json=content.to_json()))

    def live_viewer(self, executable: str) -> None:
        """Also stream to a live Rerun viewer (``--viewer``): spawns ``executable`` and sends to it over gRPC
        while the file keeps recording. Call before the first tick: the file restarts with the arm and
        layout logged again (sinks cannot be added, only replaced)."""
        rr.spawn(connect=False, executable_path=executable, default_blueprint=default_blueprint())
        self.rec.set_sinks(rr.FileSink(str(self.path)), rr.GrpcSink(), default_blueprint=default_blueprint())
        self._log_arm()
        self._log_arm_frames()

    # -- world bodies -------------------------------------------------------------------------------------
    def static_shapes(self, path: str, shapes: Sequence[Shape]) -> None:
        """Log a body's primitives (worlds.primitives.Shape, in the body frame) once, statically, under ``path``."""
        for group, archetype in shape_archetypes(shapes):
            self.rec.log(f"{path}/{group}", archetype, static=True)
        self.contents.shapes[path] = shapes

    def body_pose(self, path: str, time_s: float | None, position: Sequence[float],
                  quaternion: Sequence[float]) -> None:
        """A world body's pose, position [m] (3,) and xyzw quaternion (4,): static when ``time_s`` is None,
        else written into the coming tick's row (call before this tick's :meth:`tick`; thinned like it)."""
        self.contents.first_pose.setdefault(path, (tuple(position), tuple(quaternion)))
        if time_s is None:
            self.rec.log(path, rr.Transform3D(translation=position, quaternion=quaternion), static=True)
        elif self._ticks_seen % self.record_every == 0:  # the tick that tick() will keep
            self._poses.setdefault(time_s, {})[path] = (*position, *quaternion)

    def flush(self) -> None:
        """Send everything buffered: the block (arm, series, body poses) and the state bands."""
        batches = self._block.take()
        if batches:  # one send for the block's chunks (one per entity)
            self.rec.send_chunks([chunk for batch in batches for chunk in Chunk.from_record_batch(batch)])
            self.writer.sent_block()
        self._send_bands()

    def problem(self, timeout_s: float) -> str | None:
        """Why the file stopped being written, or None while it is healthy (:meth:`FileWriter.problem`)."""
        return self.writer.problem(timeout_s)

    def close(self) -> None:
        """Flush, send the final layout (every series, the session's length) and finish the file (with its footer
        when ``write_footer``; :meth:`FileWriter.finish`)."""
        self._end_states()
        self.flush()
        if self.videos is not None:
            self.videos.close()  # the encoders' last frames
        if self.contents.framing is not None:
            self._send_layout(self.review_content(duration_s=self._last_s))
        self.writer.finish()

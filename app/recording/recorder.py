"""Rerun recording of a session: the animated URDF arm, per-tick telemetry and events on ``sim_time``.

Per-tick values are buffered in memory and sent with ``send_columns``, one entity's batch at a time in
rotation, so that each entity is sent at least every ``flush_interval_s`` of simulated time (0.08 s: a
SIGKILL loses under 0.1 s) and every tick carries an equal share of the sending; logging costs the loop
one list append per entity per tick plus that share. See README "Recording schema".
"""

from __future__ import annotations

from collections import defaultdict, deque
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from rerun.components import ScalarBatch
from rerun.urdf import UrdfTree

from app.core.errors import ConfigError

if TYPE_CHECKING:
    from worlds.primitives import Shape

ARM_ENTITY = "/arm/joint_transforms"
SCALARS_DESCRIPTOR = rr.Scalars.descriptor_scalars()
LEVELS = {"info": rr.TextLogLevel.INFO, "warn": rr.TextLogLevel.WARN, "error": rr.TextLogLevel.ERROR}


def default_blueprint(cameras: tuple[str, ...] = ()) -> rrb.Blueprint:
    """The review layout: the 3D scene (arm, world bodies, camera frusta, tool path so far) above the camera
    images, beside tabs of time series (joints, hydraulics, twist, safety, latency, lights) and the events."""
    history = rrb.VisibleTimeRanges(rrb.VisibleTimeRange("sim_time", start=rrb.TimeRangeBoundary.infinite(),
                                                         end=rrb.TimeRangeBoundary.cursor_relative()))
    scene = rrb.Spatial3DView(name="scene", origin="/", overrides={"/tool_path": history})
    left = rrb.Vertical(scene, rrb.Horizontal(*(rrb.Spatial2DView(name=f"camera {n}", origin=f"/cameras/{n}/image")
                                                for n in cameras)), row_shares=[3, 2]) if cameras else scene
    series = rrb.TimeSeriesView
    return rrb.Blueprint(
        rrb.Horizontal(
            left,
            rrb.Vertical(
                rrb.Tabs(
                    rrb.Vertical(series(name="joints q [rad]", origin="/telemetry/joints/q"),
                                 series(name="joints qd [rad/s]", origin="/telemetry/joints/qd"),
                                 series(name="qd command [rad/s]", origin="/telemetry/joints/qd_command"),
                                 name="joints"),
                    rrb.Vertical(series(name="valves [0..1, 0.5 closed]", origin="/telemetry/valves"),
                                 series(name="pressures [Pa]", origin="/telemetry/hydraulics"),
                                 series(name="torques [N m]", origin="/telemetry/joints/torque"), name="hydraulics"),
                    rrb.Vertical(series(name="commanded twist", origin="/telemetry/command/twist"),
                                 series(name="achieved twist", origin="/telemetry/tool/twist"), name="twist"),
                    rrb.Vertical(series(name="limiter", origin="/telemetry/resolver/limiter"),
                                 series(name="resolver", origin="/telemetry/resolver"),
                                 series(name="latency [s]", origin="/telemetry/latency"), name="safety+latency"),
                    rrb.Vertical(series(name="lights (state index)", origin="/telemetry/lights"),
                                 rrb.TextLogView(name="light changes", origin="/telemetry/lights"), name="lights"),
                ),
                rrb.TextLogView(name="events", origin="/events"),
                row_shares=[3, 1],
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of xyzw quaternions, broadcasting over leading axes (..., 4)."""
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack([aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz], axis=-1)


class JointKinematics:
    """Joint transforms (parent link -> child link) for many joint values at once, as Rerun columns.

    Equivalent to ``UrdfJoint.compute_transform`` for revolute and prismatic joints, vectorised in numpy
    (one call per flush instead of one per joint).
    """

    def __init__(self, tree: UrdfTree, names: list[str]) -> None:
        joints = [tree.get_joint_by_name(name) for name in names]
        self.count = len(joints)
        self.origin = np.array([j.origin_xyz for j in joints])  # (J, 3) [m]
        self.origin_quat = np.array([_rpy_quat(j.origin_rpy) for j in joints])  # (J, 4) xyzw
        self.axis = np.array([j.axis for j in joints], dtype=float)  # (J, 3)
        self.prismatic = np.array([j.joint_type == "prismatic" for j in joints])  # (J,)
        self.parents = [j.parent_link for j in joints]
        self.children = [j.child_link for j in joints]

    def transforms(self, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Child-in-parent translations (T, J, 3) [m] and xyzw quaternions (T, J, 4) for values (T, J)."""
        angle = np.where(self.prismatic, 0.0, values)[..., None]  # (T, J, 1)
        q_axis = np.concatenate([self.axis * np.sin(angle / 2), np.cos(angle / 2)], axis=-1)  # (T, J, 4)
        quat = _quat_mul(self.origin_quat, q_axis)
        slide = np.where(self.prismatic, values, 0.0)[..., None] * self.axis  # (T, J, 3) in the joint frame
        return self.origin + _rotate(self.origin_quat, slide), quat

    def columns(self, values: np.ndarray) -> rr.ComponentColumnList:
        """Transform3D columns for joint values (T, J) [rad or m]: T * J rows, tick-major."""
        translation, quat = self.transforms(values)
        ticks = values.shape[0]
        return rr.Transform3D.columns(translation=translation.reshape(-1, 3), quaternion=quat.reshape(-1, 4),
                                      parent_frame=self.parents * ticks, child_frame=self.children * ticks)


def _rpy_quat(rpy: tuple[float, float, float]) -> np.ndarray:
    """URDF roll-pitch-yaw [rad] (fixed axes x, y, z) as an xyzw quaternion."""
    r, p, y = (np.array([np.sin(v / 2), np.cos(v / 2)]) for v in rpy)
    qx, qy, qz = np.array([r[0], 0, 0, r[1]]), np.array([0, p[0], 0, p[1]]), np.array([0, 0, y[0], y[1]])
    return _quat_mul(qz, _quat_mul(qy, qx))


def _rotate(quat: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """Rotate vectors (..., 3) by xyzw quaternions (..., 4)."""
    u, w = quat[..., :3], quat[..., 3:]
    t = 2 * np.cross(u, vec)
    return vec + w * t + np.cross(u, t)


class Recorder:
    """Writes one .rrd file.

    Args:
        path: output .rrd path (parent folders are created).
        urdf_path: the arm's URDF, logged with Rerun's URDF loader and animated per tick.
        joint_names: chain joint names (their transforms are logged from the joint angles).
        finger_joints: gripper joint names animated from the finger travel [m].
        flush_every: most ticks buffered before a batch is sent.
        flush_interval_s: most simulated time [s] buffered before a batch is sent; with the default a
            killed session loses under 0.1 s of data (Rerun's file sink writes each batch at once).
    """

    def __init__(self, path: Path, urdf_path: Path, joint_names: list[str], finger_joints: list[str],
                 flush_every: int = 20, application_id: str = "hmm_teleop", flush_interval_s: float = 0.08) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self.rec = rr.RecordingStream(application_id)
        self.rec.save(path, default_blueprint=default_blueprint())
        self.rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self.rec.log_file_from_path(urdf_path, static=True)
        self._urdf_path = urdf_path
        self._kinematics = JointKinematics(UrdfTree.from_file_path(urdf_path), joint_names + finger_joints)
        self.n_fingers = len(finger_joints)
        self.flush_every = flush_every
        self.flush_interval_s = flush_interval_s
        self.record_every = 1  # keep one tick in this many (set_rate)
        self._ticks_seen = 0
        self._times: list[float] = []
        self._columns: dict[str, list[np.ndarray]] = defaultdict(list)
        self._column_times: dict[str, list[float]] = defaultdict(list)
        self._joint_values: list[np.ndarray] = []
        self._body_poses: dict[str, list[tuple[float, ...]]] = defaultdict(list)  # world bodies (issue 5)
        self._rotation: deque[str] = deque([ARM_ENTITY])  # entities in the order they are sent
        self._known = {ARM_ENTITY}
        self._last_s = -np.inf  # [s] time of the last tick kept

    def tick(self, time_s: float, joint_values: np.ndarray, values: dict[str, np.ndarray]) -> None:
        """Buffer one control tick: arm joint values (chain [rad] then fingers [m]) and scalar telemetry.

        Each value is a 1-D array of scalars whose length is fixed per key; keys may come and go.
        With :meth:`set_rate` only one tick in ``record_every`` is kept.
        """
        self._ticks_seen += 1
        if (self._ticks_seen - 1) % self.record_every:
            return
        self._times.append(time_s)
        self._joint_values.append(joint_values)
        for key, value in values.items():
            self._columns[key].append(value)
            self._column_times[key].append(time_s)
            if key not in self._known:
                self._known.add(key)
                self._rotation.append(key)
        dt, self._last_s = time_s - self._last_s, time_s
        if len(self._times) >= self.flush_every:
            self.flush()
        elif dt > 0:
            self._flush_rotating(dt)

    def _flush_rotating(self, dt: float) -> None:
        """Send the next share of entities so each is sent at least every ``flush_interval_s`` [s]: the cost
        of a batch is spread over the ticks instead of landing on one (interactive loops keep their period)."""
        for path in self._body_poses:
            if path not in self._known:
                self._known.add(path)
                self._rotation.append(path)
        per_interval = max(1, int((self.flush_interval_s + 1e-9) // dt))  # ticks per flush interval
        for _ in range(-(-len(self._rotation) // per_interval)):
            path = self._rotation[0]
            self._rotation.rotate(-1)
            self._flush_entity(path)

    def _flush_entity(self, path: str) -> None:
        """Send one entity's buffered rows (scalars, the arm's joint transforms or a world body's poses)."""
        if path == ARM_ENTITY:
            if self._times:
                kin = self._kinematics
                times = np.repeat(np.asarray(self._times), kin.count)  # (T * J,): every joint's row per tick
                self.rec.send_columns(ARM_ENTITY, indexes=[rr.TimeColumn("sim_time", duration=times)],
                                      columns=kin.columns(np.vstack(self._joint_values)))
                self._times.clear()
                self._joint_values.clear()
        elif path in self._columns:
            rows, times = self._columns.pop(path), self._column_times.pop(path)
            values = np.vstack(rows)  # (T, k): one row of k scalars per tick
            # a prebuilt descriptor and a flat batch: ~35 % cheaper than rr.Scalars.columns(scalars=values)
            column = rr.ComponentColumn(SCALARS_DESCRIPTOR, ScalarBatch(values.ravel()),
                                        lengths=np.full(values.shape[0], values.shape[1]))
            self.rec.send_columns(path, indexes=[rr.TimeColumn("sim_time", duration=np.asarray(times))],
                                  columns=[column])
        elif path in self._body_poses:
            a = np.asarray(self._body_poses.pop(path))  # (T, 8): time [s], position [m] (3), quaternion (4)
            self.rec.send_columns(path, indexes=[rr.TimeColumn("sim_time", duration=a[:, 0])],
                                  columns=rr.Transform3D.columns(translation=a[:, 1:4], quaternion=a[:, 4:8]))

    def set_rate(self, record_hz: float, loop_hz: float) -> None:
        """Record the per-tick telemetry and the arm's animation at ``record_hz`` [Hz] instead of every tick
        (``--record-hz``: smaller files; events, images and lights changes are still logged as they happen)."""
        ratio = loop_hz / record_hz if record_hz > 0 else 0.0
        if ratio < 1 or abs(ratio - round(ratio)) > 1e-9:
            raise ConfigError(f"--record-hz {record_hz:g} must divide the loop rate {loop_hz:g} Hz "
                              "(e.g. 100, 50, 25, 20 or 10 at 100 Hz)")
        self.record_every = round(ratio)

    def event(self, time_s: float, kind: str, text: str, level: str = "info") -> None:
        """Log an event (grasp, overload, limiter change, ...) at ``time_s`` [s] on ``/events``."""
        self.rec.set_time("sim_time", duration=time_s)
        self.rec.log("/events", rr.TextLog(f"[{kind}] {text}", level=LEVELS[level]))

    def static_text(self, path: str, text: str) -> None:
        """Log a static text document (e.g. the session's configuration)."""
        self.rec.log(path, rr.TextDocument(text), static=True)

    def text(self, path: str, time_s: float, text: str, rgb: tuple[int, int, int] | None = None,
             level: str = "info") -> None:
        """Log a coloured text line (e.g. a light changing state) on ``path`` at ``time_s`` [s]."""
        self.rec.set_time("sim_time", duration=time_s)
        self.rec.log(path, rr.TextLog(text, level=LEVELS[level], color=rgb))

    def image(self, path: str, time_s: float, jpeg: bytes) -> None:
        """Log one JPEG camera image on ``path`` at its capture time ``time_s`` [s]."""
        self.rec.set_time("sim_time", duration=time_s)
        self.rec.log(path, rr.EncodedImage(contents=jpeg, media_type="image/jpeg"))

    def pinhole(self, path: str, width: int, height: int, focal_px: float) -> None:
        """Log a camera's intrinsics (static) on its image entity; OpenGL axes (x right, y up, z back)."""
        self.rec.log(path, rr.Pinhole(width=width, height=height, focal_length=float(focal_px),
                                      camera_xyz=rr.ViewCoordinates.RUB, image_plane_distance=0.3), static=True)

    def pose(self, path: str, time_s: float | None, translation: np.ndarray, rotation: np.ndarray) -> None:
        """Log an entity's pose in the world: translation [m] (3,), rotation (3, 3); static when time_s is None."""
        if time_s is not None:
            self.rec.set_time("sim_time", duration=time_s)
        self.rec.log(path, rr.Transform3D(translation=translation, mat3x3=rotation), static=time_s is None)

    def strip(self, path: str, time_s: float, points: np.ndarray, rgb: tuple[int, int, int]) -> None:
        """Log a 3D polyline (points (N, 3) [m]) at ``time_s`` [s], e.g. one segment of the tool path."""
        self.rec.set_time("sim_time", duration=time_s)
        self.rec.log(path, rr.LineStrips3D([points], colors=[rgb], radii=[0.006]))

    def scalar(self, path: str, time_s: float, values: np.ndarray) -> None:
        """Log one row of scalars at ``time_s`` [s] for values that are not recorded every tick."""
        self.rec.set_time("sim_time", duration=time_s)
        self.rec.log(path, rr.Scalars(values))

    def layout(self, blueprint: rrb.Blueprint) -> None:
        """Replace the recording's saved layout (e.g. once the session knows its cameras)."""
        self.rec.send_blueprint(blueprint, make_active=True, make_default=True)

    def live_viewer(self, executable: str) -> None:
        """Also stream to a live Rerun viewer (``--viewer``): spawns ``executable`` and sends to it over gRPC
        while the file keeps recording. Call before the first tick: the file restarts with the arm and
        layout logged again (sinks cannot be added, only replaced)."""
        rr.spawn(connect=False, executable_path=executable, default_blueprint=default_blueprint())
        self.rec.set_sinks(rr.FileSink(str(self.path)), rr.GrpcSink(), default_blueprint=default_blueprint())
        self.rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self.rec.log_file_from_path(self._urdf_path, static=True)

    # -- world bodies (task worlds, issue 5) ----------------------------------------------------------------
    def static_shapes(self, path: str, shapes: Sequence[Shape]) -> None:
        """Log a body's primitives (worlds.primitives.Shape, in the body frame) once, statically, under ``path``."""
        for kind, group in (("box", "boxes"), ("cylinder", "cylinders"), ("capsule", "capsules")):
            items = [s for s in shapes if s.kind == kind]
            if not items:
                continue
            centres = np.array([s.position for s in items])  # (k, 3) [m]
            quats = np.array([s.quaternion for s in items])  # (k, 4) xyzw
            colours = np.array([s.rgba for s in items])  # (k, 4)
            if kind == "box":
                archetype = rr.Boxes3D(centers=centres, half_sizes=[s.size for s in items], quaternions=quats,
                                       colors=colours, fill_mode="solid")
            elif kind == "cylinder":
                archetype = rr.Cylinders3D(lengths=[s.size[1] for s in items], radii=[s.size[0] for s in items],
                                           centers=centres, quaternions=quats, colors=colours, fill_mode="solid")
            else:  # Rerun's capsule starts at one end sphere's centre and runs along its +z
                ends = centres - _rotate(quats, np.array([[0.0, 0.0, s.size[1] / 2] for s in items]))
                archetype = rr.Capsules3D(lengths=[s.size[1] for s in items], radii=[s.size[0] for s in items],
                                          translations=ends, quaternions=quats, colors=colours)
            self.rec.log(f"{path}/{group}", archetype, static=True)

    def body_pose(self, path: str, time_s: float | None, position: Sequence[float],
                  quaternion: Sequence[float]) -> None:
        """A world body's pose, position [m] (3,) and xyzw quaternion (4,): static when ``time_s`` is None,
        else buffered and sent with the next batch (call before this tick's :meth:`tick`; thinned like it)."""
        if time_s is None:
            self.rec.log(path, rr.Transform3D(translation=position, quaternion=quaternion), static=True)
        elif self._ticks_seen % self.record_every == 0:  # the tick that tick() will keep
            self._body_poses[path].append((time_s, *position, *quaternion))

    def flush(self) -> None:
        """Send everything buffered, one column batch per entity."""
        for path in [ARM_ENTITY, *self._columns, *self._body_poses]:
            self._flush_entity(path)

    def close(self) -> None:
        """Flush and finish the file (writes Rerun's footer)."""
        self.flush()
        self.rec.flush()
        self.rec.disconnect()

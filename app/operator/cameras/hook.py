"""The camera hook: moves the mounts every tick, captures the selected cameras at ``rate_hz`` of simulated
time, renders them off the loop (see :mod:`app.operator.cameras.render`), records them on ``sim_time`` with the
camera frusta (``codec``: an AV1 or H.264 ``VideoStream`` per camera, :mod:`app.recording.video`, or one JPEG
image per frame) and delivers JPEG frames to the operator after ``video_delay_s``.

Headless sessions never wait for a frame except to bound the frames in flight (``max_in_flight``): the
images are recorded at their capture time either way, so the recording does not depend on machine
speed, and an image counts as shown at capture + delay. Interactive sessions never wait at all: a
capture is dropped (and counted) while ``max_in_flight`` frames are still rendering, waits (``deferred``, at
most ``LATE_DEFER_PERIODS`` of a capture period) while the loop is more than a tick behind the wall clock, and
a frame is shown once it has arrived *and* its delay has passed, so the measured video latency includes rendering.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from app.core.errors import ConfigError
from app.core.observation import Observation
from app.operator.cameras.mirror import RENDERERS, SceneDescription, describe, snapshot
from app.operator.cameras.render import RenderedFrame, Renderer, RenderRequest, make_renderer
from app.operator.cameras.rig import CAMERAS, AltAzMount, CameraView, FixedMount, Mount, RigGeometry
from app.robot.physics import Sim
from app.robot.robot_model import Pose
from app.session.context import SessionInfo, TickContext
from app.session.hooks import SessionHook

LATE_DEFER_PERIODS = 0.5  # a capture waits for the loop to catch up at most this share of a capture period
CODECS = ("av1", "h264", "jpeg")  # recorded as a VideoStream per camera (h264, av1) or a JPEG image per frame


@dataclass(frozen=True)
class CameraSettings:
    """Camera options (``--cameras``, ``--camera-size``, ``--camera-hz``, ``--video-delay``, ...).

    Attributes:
        names: cameras to render (from :func:`~app.operator.cameras.rig.parse_cameras`); only these are rendered.
        width, height: image size [px]; rate_hz: capture rate [Hz] of simulated time.
        video_delay_s: extra delay [s] before a frame reaches the operator.
        renderer: auto (EGL where it loads, else TinyRenderer), egl or tiny.
        render_in: ``process`` (a render process) or ``loop`` (in the loop's process).
        jpeg_quality: 1..100 of the operator's frames and of JPEG recordings (60: two cameras at the defaults
            record ~13 MB per minute as JPEG).
        max_in_flight: frames of one camera rendering at once before captures wait (headless) or drop.
        codec: how frames are recorded, one of ``CODECS``: ``h264`` or ``av1`` (a video stream per camera) or
            ``jpeg`` (an image per frame).
    """

    names: tuple[str, ...]
    width: int = 320
    height: int = 240
    rate_hz: float = 10.0
    video_delay_s: float = 0.0
    renderer: str = "auto"
    render_in: str = "process"
    jpeg_quality: int = 60
    max_in_flight: int = 2
    codec: str = "av1"

    def __post_init__(self) -> None:
        if not (16 <= self.width <= 4096 and 16 <= self.height <= 4096):
            raise ConfigError(f"camera size {self.width}x{self.height} px: both sides must lie in 16..4096")
        if not self.rate_hz > 0 or not self.video_delay_s >= 0 or self.max_in_flight < 1:
            raise ConfigError("cameras: need rate_hz > 0 [Hz], video_delay_s >= 0 [s] and max_in_flight >= 1; got "
                              f"{self.rate_hz}, {self.video_delay_s}, {self.max_in_flight}")
        if self.renderer not in RENDERERS:
            raise ConfigError(f"--camera-renderer {self.renderer!r}: choose one of {', '.join(RENDERERS)}")
        if not 1 <= self.jpeg_quality <= 100:
            raise ConfigError(f"--camera-quality must lie in 1..100, got {self.jpeg_quality}")
        if self.codec not in CODECS:
            raise ConfigError(f"--camera-codec {self.codec!r}: choose one of {', '.join(CODECS)}")
        if self.codec != "jpeg" and (self.width % 2 or self.height % 2):
            raise ConfigError(f"--camera-size {self.width}x{self.height}: {self.codec} video needs an even width "
                              "and height (e.g. 320x240); or record with --camera-codec jpeg")


def rig_geometry(sim: Sim, home: Pose, target: np.ndarray | None) -> RigGeometry:
    """Camera placement for the arm in ``sim``, its tool's ``home`` pose and the world's camera ``target`` [m]
    (None: below and ahead of the tool's home position) (see :class:`RigGeometry`)."""
    c = sim.client
    base = np.array(c.getLinkState(sim.arm_id, sim.joint_ids[0], computeForwardKinematics=1)[4])
    last = c.getLinkState(sim.arm_id, sim.joint_ids[-1], computeForwardKinematics=1)
    tool = c.getLinkState(sim.arm_id, sim.tool_link_id, computeForwardKinematics=1)
    rot = np.array(c.getMatrixFromQuaternion(tool[5])).reshape(3, 3)
    ahead = rot.T @ (np.array(tool[4]) - np.array(last[4]))  # tool-frame vector from the last joint to the tool
    if np.linalg.norm(ahead) < 0.01:  # tool at the last joint (e.g. a flange): look along that joint's axis
        ahead = np.array(c.getJointInfo(sim.arm_id, sim.joint_ids[-1])[13])
    forward = ahead / np.linalg.norm(ahead)
    axes = np.vstack([np.eye(3), -np.eye(3)])  # candidate tool-frame up axes
    axes = axes[np.abs(axes @ forward) < 0.5]
    up = axes[np.argmax(axes @ (home.rotation.T @ np.array([0.0, 0.0, 1.0])))]
    if target is None:
        fwd = (home.position - base) * np.array([1.0, 1.0, 0.0])
        fwd = fwd / np.linalg.norm(fwd) if np.linalg.norm(fwd) > 1e-6 else np.array([0.0, 1.0, 0.0])
        target = home.position + 0.3 * fwd - np.array([0.0, 0.0, 0.5])
    return RigGeometry(base, home.position.copy(), np.asarray(target, float), forward, up.astype(float))


@dataclass
class _Channel:
    """One renderer and the cameras it renders (one per camera in a render process; all in the loop)."""

    renderer: Renderer
    names: tuple[str, ...]
    frame: int = 0


class CameraHook(SessionHook):
    """Renders and records the selected cameras (see module docstring).

    Args:
        settings: the camera options.
        renderer_factory: makes one backend; the default follows ``settings.render_in``: one render
            process per camera (they run in parallel), or one mirror in the loop's process for all.
    """

    def __init__(self, settings: CameraSettings, renderer_factory: Callable[[], Renderer] | None = None) -> None:
        self.settings = settings
        self._factory = renderer_factory
        self.frames = {n: 0 for n in settings.names}  # images returned by the renderers, per camera
        self.dropped = 0
        self.latest: dict[str, tuple[bytes, float]] = {}  # shown to the operator: JPEG, capture time [s]
        self.latest_rgb: dict[str, tuple[np.ndarray, float]] = {}  # the same frames as RGB where the render sent it
        self.views: dict[str, CameraView] = {}  # each camera as last captured
        self.channels: list[_Channel] = []
        self.backend = ""
        self._latency: list[float] = []
        self._render_s: list[float] = []
        self._encode_s: list[float] = []  # [s] the loop's time per recorded video frame (handed to the encoder)
        self.deferred = 0  # ticks a due capture waited because the loop was late (interactive)
        self._loop_cpu_s, self._ticks = 0.0, 0  # the loop thread's CPU time [s] in after_tick, and its calls
        self._wall_offset = np.inf  # [s] least wall-clock minus loop time seen (interactive lateness)

    def on_start(self, info: SessionInfo) -> None:
        s = self.settings
        self._sim, self._sink, self._dt_s = info.sim, info.sink, info.cfg.loop_dt_s
        self.headless = info.cfg.headless
        self._video = s.codec != "jpeg" and info.cfg.record_path is not None  # the render returns RGB to encode
        self.geometry = rig_geometry(info.sim, info.home_pose, info.camera_target)
        self.mounts: dict[str, Mount] = {n: CAMERAS[n].mount(self.geometry) for n in s.names}
        self._steered = [m for m in self.mounts.values() if isinstance(m, AltAzMount)]
        self._scene: SceneDescription = describe(info.sim.client, info.sim.floor_id)
        groups = [(n,) for n in s.names] if s.render_in == "process" else [s.names]
        try:
            factory = self._factory or (lambda: make_renderer(s.render_in, s.renderer, s.jpeg_quality,
                                                              interactive=not self.headless,
                                                              pixels=s.width * s.height))
            self.channels = [_Channel(factory(), names) for names in groups]
            for channel in self.channels:
                channel.renderer.launch()  # render processes start up in parallel
            for channel in self.channels:
                channel.renderer.start(self._scene)
        except BaseException:  # the session will not call on_close for a hook that failed to start
            for channel in self.channels:
                channel.renderer.close()
            self.channels = []
            raise
        self.backend = self.channels[0].renderer.backend
        self._next_s = 0.0
        self._arrived: list[RenderedFrame] = []  # arrived, waiting for their delay
        self._shown_s = -np.inf  # capture time [s] of the newest frame shown
        self._captured: deque[float] = deque()  # capture times [s] not yet shown (headless)
        self._now_s = info.time_s
        self._move(info.observation, 0.0)
        for name, view in self.views.items():
            self._sink.pinhole(f"/cameras/{name}/image", view.width, view.height, view.focal_px)
            if isinstance(self.mounts[name], FixedMount):
                self._sink.pose(f"/cameras/{name}", None, view.eye, view.rotation)
        self._capture(info.time_s)

    def _move(self, obs: Observation, dt_s: float) -> None:
        """Place every camera for ``obs`` after ``dt_s`` [s] of mount motion (``views``)."""
        s = self.settings
        for name, mount in self.mounts.items():
            eye, rot = mount.update(obs.tool_position, obs.tool_rotation, dt_s)
            spec = CAMERAS[name]
            self.views[name] = CameraView(name, eye, rot, spec.fov_y_deg, s.width, s.height, spec.near_m)

    def _steer(self, obs: Observation, dt_s: float) -> None:
        """Advance the mounts that move by themselves (the tracking head) by ``dt_s`` [s]."""
        for mount in self._steered:
            mount.update(obs.tool_position, obs.tool_rotation, dt_s)

    def _capture(self, time_s: float) -> None:
        client = self._sim.client
        if client.getNumBodies() != self._scene.num_bodies:  # the world added bodies: mirror them too
            self._scene = describe(client, self._sim.floor_id)
            for channel in self.channels:
                channel.renderer.rebuild(self._scene)
        self._next_s = time_s + 1.0 / self.settings.rate_hz
        poses = snapshot(client, self._scene)
        for channel in self.channels:
            if channel.renderer.in_flight >= self.settings.max_in_flight:
                if not self.headless:
                    self.dropped += 1
                    continue
                self._receive([channel.renderer.wait()])
            views = tuple(self.views[n] for n in channel.names)
            channel.renderer.submit(RenderRequest(channel.frame, time_s, poses, views, raw=self._video))
            channel.frame += 1
        if self.headless:
            self._captured.append(time_s)
        for name, view in self.views.items():
            if not isinstance(self.mounts[name], FixedMount):
                self._sink.pose(f"/cameras/{name}", time_s, view.eye, view.rotation)

    def _receive(self, frames: list[RenderedFrame]) -> None:
        for frame in frames:
            self._render_s.append(frame.render_s)
            for name, jpeg in frame.images.items():
                self.frames[name] += 1
                rgb = frame.rgb.get(name)
                if rgb is None:
                    self._sink.image(f"/cameras/{name}/image", frame.time_s, jpeg)
                    continue
                t0 = time.perf_counter()
                self._sink.video_frame(f"/cameras/{name}/image", frame.time_s, rgb, self.settings.codec)
                self._encode_s.append(time.perf_counter() - t0)
            self._arrived.append(frame)

    def _deliver(self, now_s: float) -> None:
        """Show every arrived frame whose delay has passed; headless, a capture counts as shown at capture +
        delay even while it is still rendering (rendering takes no simulated time)."""
        delay = self.settings.video_delay_s
        due = [f for f in self._arrived if f.time_s + delay <= now_s + 1e-9]
        if due:
            self._arrived = [f for f in self._arrived if f.time_s + delay > now_s + 1e-9]
        for frame in sorted(due, key=lambda f: f.time_s):
            self.latest.update({n: (jpeg, frame.time_s) for n, jpeg in frame.images.items()})
            self.latest_rgb.update({n: (rgb, frame.time_s) for n, rgb in frame.rgb.items()})
            if not self.headless:
                self._latency.append(now_s - frame.time_s)
                self._shown_s = max(self._shown_s, frame.time_s)
        while self.headless and self._captured and self._captured[0] + delay <= now_s + 1e-9:
            self._shown_s = self._captured.popleft()
            self._latency.append(delay)

    def _late(self, time_s: float) -> bool:
        """Interactive: True while the loop runs more than one tick behind the wall clock (measured from the
        tick it was furthest ahead), so a capture can wait for a tick with time to spare."""
        if self.headless:
            return False
        offset = time.perf_counter() - time_s
        self._wall_offset = min(self._wall_offset, offset)
        return offset - self._wall_offset > self._dt_s

    def after_tick(self, ctx: TickContext) -> None:
        cpu0 = time.thread_time()
        self._steer(ctx.observation, ctx.dt_s)
        if ctx.time_s >= self._next_s - 1e-9:
            if self._late(ctx.time_s) and ctx.time_s < self._next_s + LATE_DEFER_PERIODS / self.settings.rate_hz:
                self.deferred += 1  # the loop is behind: capture on a later tick, when it has caught up
            else:
                self._move(ctx.observation, 0.0)  # the views are placed only when they are captured
                self._capture(ctx.time_s)
        for channel in self.channels:
            self._receive(channel.renderer.poll())
        self._deliver(ctx.time_s)
        self._now_s = ctx.time_s
        ctx.sink.scalars(self.scalars())
        self._loop_cpu_s += time.thread_time() - cpu0
        self._ticks += 1

    def scalars(self) -> dict[str, np.ndarray]:
        """Video latency [s] and the steered mounts' pointing, per tick (``/telemetry/latency/video_s``, ...)."""
        out = {"/telemetry/latency/video_s": np.array([self._now_s - self._shown_s if np.isfinite(self._shown_s)
                                                      else np.nan])}
        for name, mount in self.mounts.items():
            if isinstance(mount, AltAzMount):
                out[f"/telemetry/cameras/{name}/mount"] = np.array([mount.azimuth, mount.altitude, *mount.rates])
        return out

    def drain(self) -> None:
        """Wait for every frame still rendering and record it (the session's end, before its metrics)."""
        for channel in self.channels:
            while channel.renderer.in_flight:
                self._receive([channel.renderer.wait()])
        self._deliver(self._now_s)

    def metrics(self) -> dict[str, object]:
        self.drain()
        s = self.settings
        lat = np.asarray(self._latency)
        return {"cameras": {
            "names": list(s.names), "width": s.width, "height": s.height, "rate_hz": s.rate_hz,
            "renderer": self.backend, "render_in": s.render_in, "frames": dict(self.frames),
            "dropped": self.dropped, "deferred": self.deferred, "render_cpu_s": float(np.sum(self._render_s)),
            "loop_cpu_us_per_tick": 1e6 * self._loop_cpu_s / self._ticks if self._ticks else None,
            "render_ms_mean": 1e3 * float(np.mean(self._render_s)) if self._render_s else None,
            "codec": s.codec,
            "encode_ms_mean": 1e3 * float(np.mean(self._encode_s)) if self._encode_s else None,
            "video_delay_s": s.video_delay_s,
            "video_latency_s": {"mean": float(lat.mean()), "max": float(lat.max())} if lat.size else None}}

    def on_close(self) -> None:
        try:
            self.drain()  # every captured frame ends up in the recording
        finally:
            channels, self.channels = self.channels, []
            for channel in channels:
                channel.renderer.close()

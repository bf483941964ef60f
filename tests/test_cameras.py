"""Cameras: every configuration renders images of the right size, only the selected cameras are rendered,
the tracking head keeps the tool in view, the render process matches in-loop rendering, and a recording
carries the layout, the camera entities and the documented schema paths."""

from __future__ import annotations

from typing import ClassVar

import cv2
import numpy as np
import pytest

from app.core.config import CameraConfig, SessionConfig
from app.core.errors import ConfigError
from app.operator.cameras import PRESETS, CameraHook, CameraSettings, parse_cameras
from app.operator.cameras.render import LoopRenderer
from app.operator.cameras.rig import CameraView
from app.operator.hooks import build_hooks
from app.session.loop import Session


def _decode(jpeg: bytes) -> np.ndarray:
    return cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)


class CountingRenderer(LoopRenderer):
    """The in-loop renderer; the test reads how many views its mirror rendered."""


def _run(names: tuple[str, ...], seconds: float, **settings: object) -> tuple[CameraHook, list[LoopRenderer], dict]:
    made: list[LoopRenderer] = []

    def factory() -> LoopRenderer:
        made.append(CountingRenderer("tiny"))
        return made[-1]

    hook = CameraHook(CameraSettings(names, render_in="loop", **settings), renderer_factory=factory)
    with Session(SessionConfig(actuators="ideal", duration_s=seconds), hooks=[hook]) as session:
        metrics = session.run()
    return hook, made, metrics


@pytest.mark.parametrize("preset", [p for p in PRESETS if p != "none"])
def test_each_configuration_renders_its_cameras_at_the_configured_size(preset: str) -> None:
    hook, made, metrics = _run(parse_cameras(preset), 0.5, width=160, height=96)
    assert set(hook.latest) == set(PRESETS[preset])
    for jpeg, _ in hook.latest.values():
        assert _decode(jpeg).shape == (96, 160, 3)
    captures = 6  # t = 0, 0.1, ..., 0.5 s at 10 Hz
    assert metrics["cameras"]["frames"] == {n: captures for n in PRESETS[preset]}
    assert made[0].mirror is None and len(made) == 1  # closed; one mirror for all cameras in the loop


def test_only_selected_cameras_are_rendered() -> None:
    made: list[LoopRenderer] = []

    def factory() -> LoopRenderer:
        made.append(CountingRenderer("tiny"))
        return made[-1]

    hook = CameraHook(CameraSettings(("tool",), render_in="loop", rate_hz=5.0), renderer_factory=factory)
    with Session(SessionConfig(actuators="ideal", duration_s=1.0), hooks=[hook]) as session:
        session.run()
        assert made[0].mirror.renders == 6  # one view per capture at 5 Hz over 1 s (t = 0 included)
    assert set(hook.frames) == {"tool"}
    hooks = build_hooks(SessionConfig(actuators="ideal", cameras=CameraConfig(cameras="none")))
    assert not any(isinstance(h, CameraHook) for h in hooks)  # none: no renderer at all


def test_unknown_camera_names_list_the_choices() -> None:
    with pytest.raises(ConfigError, match=r"head\+tool.*stereo.*tracking.*none.*head, tool, left, right, track"):
        parse_cameras("head+periscope")


def test_tracking_camera_keeps_the_tool_in_the_central_half() -> None:
    class Check(CameraHook):
        worst = 0.0  # largest tool offset from the image centre, 1.0 = the edge of the central half
        pointing: ClassVar[list[tuple[float, float]]] = []

        def after_tick(self, ctx) -> None:
            super().after_tick(ctx)
            self._move(ctx.observation, 0.0)  # where the head points now
            view: CameraView = self.views["track"]
            u, v = view.project(ctx.observation.tool_position)
            off = max(abs(u - view.width / 2) / (view.width / 4), abs(v - view.height / 2) / (view.height / 4))
            Check.worst = max(Check.worst, off)
            Check.pointing.append((self.mounts["track"].azimuth, self.mounts["track"].altitude))

    hook = Check(CameraSettings(("track",), render_in="loop", rate_hz=1.0, width=64, height=48),
                 renderer_factory=lambda: LoopRenderer("tiny"))
    cfg = SessionConfig(actuators="ideal", duration_s=None)  # the empty world's whole tour
    with Session(cfg, hooks=[hook]) as session:
        start = session.observation.tool_position.copy()
        metrics = session.run()
        travelled = np.linalg.norm(session.observation.tool_position - start)
    assert metrics["end_reason"] == "driver_finished" and metrics["tool_path_m"] > 0.8 > travelled
    assert Check.worst < 0.5, Check.worst  # well inside the central half
    turned = np.ptp(np.array(Check.pointing), axis=0)
    assert turned[0] > 0.05 and turned[1] > 0.05, turned  # [rad] the head turned and tilted to follow the tool
    rates = hook.mounts["track"].rates
    assert np.all(np.abs(rates) <= hook.mounts["track"].max_rate + 1e-12)


def test_render_process_gives_the_same_images_as_the_loop() -> None:
    names = ("head", "tool")
    loop_hook, _, _ = _run(names, 0.3)
    proc_hook = CameraHook(CameraSettings(names, render_in="process", renderer="tiny"))
    with Session(SessionConfig(actuators="ideal", duration_s=0.3), hooks=[proc_hook]) as session:
        metrics = session.run()
    assert metrics["cameras"]["frames"] == {"head": 4, "tool": 4}
    for name in names:
        assert loop_hook.latest[name] == proc_hook.latest[name]  # same mirror, same JPEG bytes


def test_recording_has_layout_camera_frames_and_schema_paths(tmp_path) -> None:
    from rerun.chunk import RrdReader

    from app.recording.read import read_series

    cams = CameraConfig(cameras="tracking", render_in="loop", renderer="tiny", size_px=(96, 64))
    rrd = tmp_path / "cams.rrd"
    cfg = SessionConfig(actuators="ideal", duration_s=1.0, record_path=rrd, cameras=cams)
    with Session(cfg, hooks=build_hooks(cfg)) as session:
        session.run()
    reader = RrdReader(rrd)
    components: dict[str, set[str]] = {}
    rows: dict[str, int] = {}
    for chunk in reader.stream():
        names = {n for n in chunk.to_record_batch().schema.names if ":" in n}
        components.setdefault(chunk.entity_path, set()).update(names)
        if "VideoStream:sample" in names:  # the default --camera-codec av1: one video sample per frame
            rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + chunk.num_rows
    assert rows == {"/cameras/track/image": 11, "/cameras/tool/image": 11}  # history: every frame at 10 Hz
    for name in ("track", "tool"):
        assert "Pinhole:image_from_camera" in components[f"/cameras/{name}/image"]
        assert "Transform3D:translation" in components[f"/cameras/{name}"]
    series = read_series(rrd)
    for path in ("/telemetry/lights/interface", "/telemetry/lights/manipulator", "/telemetry/latency/video_s",
                 "/telemetry/latency/input_to_valve_s", "/telemetry/cameras/track/mount", "/telemetry/joints/q",
                 "/telemetry/command/twist", "/telemetry/tool/twist"):
        assert len(series[path][0]) >= 100, path  # every tick of 1 s at 100 Hz
    assert "LineStrips3D:strips" in components["/tool_path"]
    layouts = []  # view origins of each saved blueprint (the session sends one with its cameras)
    for store in reader.blueprints():
        origins = set()
        for chunk in reader.stream(store=store):
            batch = chunk.to_record_batch()
            for column in batch.schema.names:
                if column.endswith("origin"):
                    origins.update(v[0] for v in batch.column(column).to_pylist() if v)
        layouts.append(origins)
    want = {"/", "/cameras/track/image", "/cameras/tool/image", "/telemetry", "/events"}
    assert any(want <= origins for origins in layouts), layouts


def test_analytic_floor_matches_tinyrenderers_own_floor() -> None:
    import pybullet

    from app.operator.cameras.hook import rig_geometry
    from app.operator.cameras.mirror import Mirror, describe, snapshot
    from app.operator.cameras.rig import CAMERAS

    with Session(SessionConfig(actuators="ideal", duration_s=None)) as session:
        for _ in range(150):
            session.tick()  # the scripted operator moves the arm away from home
        c = session.sim.client
        mirror = Mirror("tiny")
        scene = describe(c, session.sim.floor_id)
        mirror.build(scene)
        mirror.place(snapshot(c, scene))
        geometry = rig_geometry(session.sim, session.home_pose, session.world.camera_target())
        obs = session.observation
        for name in ("head", "tool", "left"):
            eye, rot = CAMERAS[name].mount(geometry).update(obs.tool_position, obs.tool_rotation, 0.0)
            view = CameraView(name, eye, rot, CAMERAS[name].fov_y_deg, 160, 120, CAMERAS[name].near_m)
            ours = mirror.render(view).astype(int)
            _, _, rgba, _, _ = c.getCameraImage(160, 120, view.view_matrix(), view.projection_matrix(),
                                                renderer=pybullet.ER_TINY_RENDERER, shadow=0,
                                                flags=pybullet.ER_NO_SEGMENTATION_MASK)
            theirs = np.asarray(rgba, np.uint8).reshape(120, 160, 4)[:, :, :3].astype(int)
            # the same picture up to square edges moving by a pixel (and aliasing near the horizon)
            near_edge = np.min([np.abs(ours - np.roll(theirs, (dy, dx), axis=(0, 1))).max(axis=2)
                                for dy in (-1, 0, 1) for dx in (-1, 0, 1)], axis=0)
            assert np.mean(near_edge[30:] > 12) < 0.01, (name, np.mean(near_edge[30:] > 12))
            assert np.abs(ours - theirs).mean() < 10
        mirror.close()


def test_egl_renders_where_its_plugin_loads() -> None:
    from app.operator.cameras.mirror import Mirror, describe, snapshot
    from app.operator.cameras.rig import look_rotation

    try:
        mirror = Mirror("egl")
    except ConfigError as exc:
        pytest.skip(str(exc))
    with Session(SessionConfig(actuators="ideal", duration_s=None)) as session:
        scene = describe(session.sim.client, session.sim.floor_id)
        mirror.build(scene)
        mirror.place(snapshot(session.sim.client, scene))
        tool = session.observation.tool_position
        eye = tool + np.array([-1.5, -1.5, 1.0])
        view = CameraView("egl", eye, look_rotation(tool - eye, np.array([0.0, 0.0, 1.0])), 50.0, 64, 48)
        image = mirror.render(view)
    mirror.close()
    assert mirror.backend == "egl" and image.shape == (48, 64, 3) and image.std() > 10


def test_auto_renderer_takes_egl_for_large_images_on_software_opengl() -> None:
    from app.operator.cameras.mirror import SOFTWARE_EGL_MIN_PIXELS, Mirror

    small = Mirror("auto", pixels=320 * 240)
    try:
        if "software OpenGL" not in small.note:
            pytest.skip(f"no software-OpenGL EGL here (auto gave {small.backend}: {small.note or 'hardware OpenGL'})")
        large = Mirror("auto", pixels=SOFTWARE_EGL_MIN_PIXELS)
        try:
            assert small.backend == "tiny" and large.backend == "egl"  # TinyRenderer's cost grows with the pixels
        finally:
            large.close()
    finally:
        small.close()

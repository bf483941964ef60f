"""Stereo viewing: the stereo-tracking pair turns with the alt-az head as one rigid pair, renders two views with
parallax, and the console composes it side by side or as a red-cyan anaglyph."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from app.core.config import SessionConfig
from app.core.errors import ConfigError
from app.operator.cameras import CameraHook, CameraSettings, parse_cameras
from app.operator.cameras.rig import AltAzMount, StereoHeadMount
from app.operator.stereo_view import StereoView, anaglyph
from app.session.loop import Session


def test_the_stereo_tracking_pair_turns_with_the_head_as_one_rigid_pair() -> None:
    assert parse_cameras("stereo-tracking") == ("track_left", "track_right")
    pivot = np.array([0.0, -1.0, 2.0])
    left, right, head = StereoHeadMount(pivot, -1.0), StereoHeadMount(pivot, 1.0), AltAzMount(pivot)
    rng = np.random.default_rng(3)
    tool = np.array([1.0, 1.5, 1.2])
    for _ in range(200):
        tool = tool + rng.normal(0.0, 0.02, 3)
        (el, rl), (er, rr), (eh, rh) = (m.update(tool, np.eye(3), 0.01) for m in (left, right, head))
        assert np.allclose(rl, rr) and np.allclose(rl, rh)  # parallel eyes, aimed like the tracking head
        assert np.allclose(er - el, 0.2 * rl[:, 0]) and np.allclose((el + er) / 2, eh)  # 0.2 m baseline about it
    look = -rl[:, 2]
    to_tool = (tool - eh) / np.linalg.norm(tool - eh)
    assert look @ to_tool > np.cos(np.radians(5))  # still on the tool after it wandered
    with pytest.raises(ConfigError):
        StereoHeadMount(pivot, 0.5)


def test_the_pair_renders_two_views_with_parallax() -> None:
    hook = CameraHook(CameraSettings(("track_left", "track_right"), 160, 120, rate_hz=5.0, render_in="loop",
                                     renderer="tiny"))
    with Session(SessionConfig(actuators="ideal", duration_s=0.25), hooks=[hook]) as session:
        session.run()
    left, right = (cv2.imdecode(np.frombuffer(hook.latest[n][0], np.uint8), cv2.IMREAD_COLOR)
                   for n in ("track_left", "track_right"))
    assert left.shape == right.shape == (120, 160, 3)
    assert np.abs(left.astype(int) - right.astype(int)).mean() > 2  # the eyes see the scene from 0.2 m apart


def test_the_console_composes_side_by_side_and_anaglyph_views() -> None:
    import pygame

    red, cyan = np.zeros((48, 64, 3), np.uint8), np.zeros((48, 64, 3), np.uint8)
    red[..., 2], cyan[..., :2] = 200, 150  # BGR
    glyph = anaglyph(red, cyan)
    assert np.all(glyph[..., 2] == round(0.299 * 200)) and np.all(glyph[..., :2] == 150)
    latest = {n: (cv2.imencode(".png", img)[1].tobytes(), 0.5) for n, img in (("track_left", red),
                                                                              ("track_right", cyan))}
    pygame.display.init()
    try:
        screen = pygame.display.set_mode((128, 48))
        names = ("track_left", "track_right")
        assert StereoView("side-by-side").draw(pygame, screen, names, latest, (64, 48)) == names
        assert screen.get_at((10, 10))[:3] == (200, 0, 0) and screen.get_at((100, 10))[:3] == (0, 150, 150)
        assert StereoView("anaglyph").draw(pygame, screen, names, latest, (64, 48)) == names
        assert screen.get_at((10, 10))[:3] == (60, 150, 150) and screen.get_at((100, 10))[:3] == (0, 0, 0)
        assert StereoView().draw(pygame, screen, ("track_right", "track_left"), latest, (64, 48)) == ()
    finally:
        pygame.display.quit()

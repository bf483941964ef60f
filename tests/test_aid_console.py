"""The console's aid panel: the ghost arm drawn over a camera view, the status line, and the V key toggling the
guidance fixture in the running session."""

from __future__ import annotations

import numpy as np

from app.core.aids_config import AidsConfig
from app.core.config import InjectionConfig, SessionConfig
from app.operator.aid_view import GHOST_RGB
from app.operator.cameras import CameraHook, CameraSettings
from app.operator.cameras.render import LoopRenderer
from app.operator.console import ConsoleHook
from app.session.loop import Session
from app.session.predict import PredictiveDisplay
from tests.conftest import ConstantDriver


def test_the_console_draws_the_ghost_over_the_camera_and_toggles_the_fixture_with_v() -> None:
    cams = CameraHook(CameraSettings(("head",), render_in="loop"), renderer_factory=lambda: LoopRenderer("tiny"))
    ghost = PredictiveDisplay()
    console = ConsoleHook(cams, refresh_hz=1000.0, ghost=ghost)
    cfg = SessionConfig(actuators="ideal", duration_s=None, headless=False, aids=AidsConfig(aids="predict"),
                        injection=InjectionConfig(delay_ms=300))
    driver = ConstantDriver(enable=True, twist=(0.0, 0.0, -1.0, 0.0, 0.0, 0.0))
    with Session(cfg, driver=driver, hooks=[cams, ghost, console]) as session:
        for _ in range(40):
            session.tick()
        import pygame

        lay = console.layout
        pixels = pygame.surfarray.array3d(console.screen)  # (width, height, 3)
        tile = pixels[lay.tiles_x:lay.tiles_x + lay.tile[0], 30:lay.tile[1]]
        assert np.sum(np.all(tile == GHOST_RGB, axis=2)) > 50  # the ghost's edges over the head camera's view
        aids, ghost_line = console.aids.status(console._tick)
        assert aids == "aids: none" and "ghost 300 ms ahead" in ghost_line and "mm from the arm" in ghost_line
        assert "fixture" not in session.aids.chain.enabled
        console.aids.keys(frozenset({"v"}))
        console.aids.keys(frozenset({"v"}))  # held: no second toggle
        assert "fixture" in session.aids.chain.enabled
        console.aids.keys(frozenset())
        console.aids.keys(frozenset({"v"}))
        assert "fixture" not in session.aids.chain.enabled
        assert [e["text"] for e in session.metrics.events if e["kind"] == "aid"] == ["fixture switched on",
                                                                                   "fixture switched off"]

"""Operator cameras (``--cameras``): off-screen PyBullet rendering of the seed's camera configurations.

``rig`` places the cameras (fixed head cameras, a tool camera, an altitude-azimuth tracking head),
``mirror`` copies the scene into a render-only client, ``render`` runs it in the loop or in a render
process, ``hook`` schedules, records and delivers the frames. See docs/operator-feedback.md.
"""

from __future__ import annotations

from app.core.config import CameraConfig
from app.operator.cameras.hook import CameraHook, CameraSettings
from app.operator.cameras.rig import CAMERAS, PRESETS, parse_cameras

__all__ = ["CAMERAS", "PRESETS", "CameraHook", "CameraSettings", "parse_cameras", "settings_from_config"]


def settings_from_config(config: CameraConfig) -> CameraSettings | None:
    """CameraSettings from the session's camera settings, or None for ``--cameras none`` (names checked here)."""
    names = parse_cameras(config.cameras)
    if not names:
        return None
    width, height = config.size_px
    return CameraSettings(names, width, height, config.rate_hz, config.video_delay_ms / 1e3, config.renderer,
                          config.render_in, config.quality, codec=config.codec)

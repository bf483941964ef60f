"""Operator cameras (``--cameras``): off-screen PyBullet rendering of the seed's camera configurations.

``rig`` places the cameras (fixed head cameras, a tool camera, an altitude-azimuth tracking head),
``mirror`` copies the scene into a render-only client, ``render`` runs it in the loop or in a render
process, ``hook`` schedules, records and delivers the frames. See docs/operator-feedback.md.
"""

from __future__ import annotations

import argparse

from app.core.errors import ConfigError
from app.operator.cameras.hook import CameraHook, CameraSettings
from app.operator.cameras.render import RENDER_IN
from app.operator.cameras.rig import CAMERAS, PRESETS, parse_cameras

__all__ = ["CAMERAS", "PRESETS", "CameraHook", "CameraSettings", "add_arguments", "parse_cameras", "settings_from_args"]


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT in pixels (e.g. 320x240), got {text!r}") from None
    return w, h


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The camera flags (grouped under "cameras")."""
    g = parser.add_argument_group("cameras")
    g.add_argument("--cameras", default="none", metavar="CONFIG",
                   help=f"cameras to render: {' | '.join(PRESETS)}, or names joined by '+' from "
                        f"{', '.join(CAMERAS)} (default none)")
    g.add_argument("--camera-size", type=_size, default=(320, 240), metavar="WxH",
                   help="image size [px] (default 320x240)")
    g.add_argument("--camera-hz", type=float, default=10.0, metavar="HZ",
                   help="capture rate [Hz] of simulated time (default 10)")
    g.add_argument("--video-delay", type=float, default=0.0, metavar="MS",
                   help="extra delay [ms] before a camera frame reaches the operator (default 0)")
    g.add_argument("--camera-renderer", default="auto", choices=("auto", "egl", "tiny"),
                   help="auto: PyBullet's EGL plugin where it loads, else TinyRenderer (default auto)")
    g.add_argument("--camera-quality", type=int, default=60, metavar="Q",
                   help="JPEG quality 1..100 of recorded frames (default 60: ~13 MB/min for two 320x240 cameras)")
    g.add_argument("--render-in", default="process", choices=tuple(RENDER_IN),
                   help="render in a separate process (default) or in the loop's process")


def settings_from_args(args: argparse.Namespace) -> CameraSettings | None:
    """CameraSettings from the parsed flags, or None for ``--cameras none``."""
    names = parse_cameras(getattr(args, "cameras", "none"))
    if not names:
        return None
    width, height = getattr(args, "camera_size", (320, 240))
    delay_ms = getattr(args, "video_delay", 0.0)
    if delay_ms < 0:
        raise ConfigError(f"--video-delay must be >= 0 ms, got {delay_ms}")
    return CameraSettings(names, width, height, getattr(args, "camera_hz", 10.0), delay_ms / 1e3,
                          getattr(args, "camera_renderer", "auto"), getattr(args, "render_in", "process"),
                          getattr(args, "camera_quality", 60))

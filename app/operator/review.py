"""``python main.py review FILE``: open a recording in the Rerun viewer, or print the command without a display.

Also :class:`ReviewHook`, which gives every recording its review layout (the default blueprint
with this session's cameras) and the tool path in the 3D view.
"""

from __future__ import annotations

import argparse
import os
import subprocess
from pathlib import Path

import numpy as np

from app.core.errors import ConfigError
from app.recording.repair import rerun_cli
from app.session.context import SessionInfo, TickContext
from app.session.hooks import SessionHook
from app.session.telemetry import TelemetrySink

PATH_COLOUR = (255, 60, 200)


class ReviewHook(SessionHook):
    """Sends the layout once and logs the tool path as one ``/tool_path`` segment every ``segment_s`` [s];
    with ``viewer`` it first connects a live Rerun viewer (``--viewer``); ``record_hz`` thins the per-tick
    telemetry (``--record-hz``). ``build_hooks`` puts it first, so the live viewer is connected before any
    other hook logs."""

    def __init__(self, cameras: tuple[str, ...] = (), segment_s: float = 0.25, viewer: bool = False,
                 record_hz: float | None = None) -> None:
        self.cameras, self.segment_s, self.viewer, self.record_hz = cameras, segment_s, viewer, record_hz
        self._points: list[np.ndarray] = []

    def on_start(self, info: SessionInfo) -> None:
        self._sink: TelemetrySink = info.sink
        if self.viewer:
            info.sink.live_viewer(rerun_cli())
        info.sink.camera_layout(self.cameras)
        if self.record_hz is not None:
            info.sink.set_rate(self.record_hz, info.cfg.loop_hz)
        self._points = [info.observation.tool_position.copy()]
        self._since_s = self._now_s = info.time_s

    def after_tick(self, ctx: TickContext) -> None:
        self._points.append(ctx.observation.tool_position.copy())
        self._now_s = ctx.time_s
        if ctx.time_s - self._since_s >= self.segment_s - 1e-9:
            self._send(ctx.time_s)

    def _send(self, time_s: float) -> None:
        if len(self._points) > 1:
            self._sink.strip("/tool_path", time_s, np.array(self._points), PATH_COLOUR)
        self._points = self._points[-1:]  # the next segment starts where this one ends
        self._since_s = time_s

    def on_close(self) -> None:
        self._send(self._now_s)


def has_display() -> bool:
    """True when a window can be opened (X11 or Wayland)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def main(argv: list[str]) -> int:
    """Entry point of ``python main.py review``."""
    p = argparse.ArgumentParser(prog="python main.py review", description=__doc__)
    p.add_argument("file", type=Path, help="the .rrd recording to open")
    args = p.parse_args(argv)
    if not args.file.is_file():
        what = "is a folder" if args.file.is_dir() else "does not exist"
        raise ConfigError(f"{args.file} {what}; pass a recording written with --record")
    command = [rerun_cli(), str(args.file)]
    if not has_display():
        print("no display here; open the recording on a machine with one:\n  " + " ".join(command))
        return 0
    subprocess.Popen(command, start_new_session=True)
    print(f"opened {args.file} in the Rerun viewer")
    return 0

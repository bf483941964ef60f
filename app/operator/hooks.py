"""Operator feedback and session review, assembled for the CLI: the flags (:func:`add_arguments`) and the
session hooks they ask for (:func:`build_hooks`), in the order they must run.

Order (the loop calls hooks in list order, after its own stages: task, status lights, driver feedback):
review layout (and the live viewer, which must come before anything else is logged), the command log,
cameras, the predictive display (``--aids predict``), the console (interactive only; it shows the cameras, the
lights and the ghost arm), and the clean-stop hook last.
The injected link (``--inject-*``) is no hook: the session puts it around the driver before connecting it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from app.core import aids_config
from app.core.command_log import default_log_path
from app.core.config import SessionConfig
from app.core.errors import ConfigError
from app.operator import cameras
from app.operator.console import ConsoleHook
from app.operator.review import ReviewHook, has_display
from app.recording.repair import compact
from app.session.command_log import CommandLogHook
from app.session.hooks import SessionHook
from app.session.predict import PredictiveDisplay
from app.session.stop import StopHook


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Every feedback, review, injection, recording and operator-aid flag."""
    cameras.add_arguments(parser)
    aids_config.add_arguments(parser)
    g = parser.add_argument_group("operator console and review")
    g.add_argument("--no-console", action="store_true", help="interactive mode without the operator console window")
    g.add_argument("--console-hz", type=float, default=15.0, metavar="HZ", help="console redraw rate [Hz] (default 15)")
    g.add_argument("--viewer", action="store_true", help="also stream the session to a live Rerun viewer")
    g.add_argument("--record-hz", type=float, default=None, metavar="HZ",
                   help="record the per-tick telemetry at HZ, a divisor of --loop-hz (default: every tick)")
    g.add_argument("--no-compact", action="store_true",
                   help="keep the live recording as written (default: compact it when the session ends)")
    g.add_argument("--commands-out", type=Path, default=None, metavar="FILE",
                   help="write the operator command stream here (default with --record: REC.commands.jsonl)")
    g = parser.add_argument_group("latency injection (command path)")
    g.add_argument("--inject-delay", type=float, default=0.0, metavar="MS", help="command delay [ms] (default 0)")
    g.add_argument("--inject-jitter", type=float, default=0.0, metavar="MS",
                   help="uniform jitter [ms] around the delay, +-MS (default 0)")
    g.add_argument("--inject-loss", type=float, default=0.0, metavar="P",
                   help="probability a command is lost, in [0, 1) (default 0)")


def build_hooks(cfg: SessionConfig) -> list[SessionHook]:
    """The hooks for ``cfg`` (its ``extra`` holds the parsed flags; missing flags take their defaults)."""
    args = cfg.extra
    camera_settings = cameras.settings_from_args(args)
    names = camera_settings.names if camera_settings is not None else ()
    viewer = bool(getattr(args, "viewer", False))
    if viewer and (cfg.record_path is None or not has_display()):
        raise ConfigError("--viewer needs --record PATH (the viewer shows the recording live) and a display")
    hooks: list[SessionHook] = [ReviewHook(names, viewer=viewer, record_hz=getattr(args, "record_hz", None))]
    log_path = getattr(args, "commands_out", None)
    if log_path is None and cfg.record_path is not None:
        log_path = default_log_path(cfg.record_path)
    if log_path is not None:
        hooks.append(CommandLogHook(Path(log_path)))
    camera_hook = cameras.CameraHook(camera_settings) if camera_settings is not None else None
    if camera_hook is not None:
        hooks.append(camera_hook)
    aids = aids_config.AidsConfig.from_args(args)
    ghost = PredictiveDisplay() if aids.on("predict") else None
    if ghost is not None:
        hooks.append(ghost)
    if not cfg.headless and not getattr(args, "no_console", False):
        hooks.append(ConsoleHook(camera_hook, getattr(args, "console_hz", 15.0), ghost=ghost,
                                 stereo_view=aids.stereo_view))
    hooks.append(StopHook())
    return hooks


def finish_recording(cfg: SessionConfig) -> None:
    """After the session closed and its metrics were written: compact its recording in place (unless
    ``--no-compact``). A signal meanwhile leaves the complete, uncompacted recording."""
    if cfg.record_path is None or not cfg.record_path.is_file() or getattr(cfg.extra, "no_compact", False):
        return
    try:
        compact(cfg.record_path)
    except KeyboardInterrupt:
        print(f"compaction interrupted: {cfg.record_path} is complete but not compacted", file=sys.stderr)


def stop_hook(hooks: list[SessionHook]) -> StopHook:
    """The clean-stop hook of ``hooks`` (to pass to :func:`app.session.stop.install`)."""
    return next(h for h in hooks if isinstance(h, StopHook))

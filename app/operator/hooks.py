"""Operator feedback and session review, assembled for the CLI: the session hooks its settings ask for
(:func:`build_hooks`; the flags are generated from ``app.core.config``), in the order they must run.

Order (the loop calls hooks in list order, after its own stages: task, status lights, driver feedback):
review layout (and the live viewer, which must come before anything else is logged), the command log,
cameras, the predictive display (``--aids predict``), the console (interactive only; it shows the cameras, the
lights and the ghost arm), and the clean-stop hook last.
The injected link (``--inject-*``) is no hook: the session puts it around the driver before connecting it.
"""

from __future__ import annotations

import sys
from pathlib import Path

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


def build_hooks(cfg: SessionConfig) -> list[SessionHook]:
    """The hooks ``cfg`` asks for (its ``recording``, ``cameras``, ``console``, ``injection`` and ``aids`` settings)."""
    camera_settings = cameras.settings_from_config(cfg.cameras)
    names = camera_settings.names if camera_settings is not None else ()
    rec = cfg.recording
    if rec.viewer and (cfg.record_path is None or not has_display()):
        raise ConfigError("--viewer needs --record PATH (the viewer shows the recording live) and a display")
    hooks: list[SessionHook] = [ReviewHook(names, viewer=rec.viewer, record_hz=rec.record_hz)]
    log_path = rec.commands_out
    if log_path is None and cfg.record_path is not None:
        log_path = default_log_path(cfg.record_path)
    if log_path is not None:
        hooks.append(CommandLogHook(Path(log_path)))
    camera_hook = cameras.CameraHook(camera_settings) if camera_settings is not None else None
    if camera_hook is not None:
        hooks.append(camera_hook)
    ghost = PredictiveDisplay() if cfg.aids.on("predict") else None
    if ghost is not None:
        hooks.append(ghost)
    if not cfg.headless and cfg.console.enabled:
        hooks.append(ConsoleHook(camera_hook, cfg.console.rate_hz, ghost=ghost, stereo_view=cfg.aids.stereo_view))
    hooks.append(StopHook())
    return hooks


def finish_recording(cfg: SessionConfig) -> None:
    """After the session closed and its metrics were written: compact its recording in place (unless
    ``--no-compact``). A signal meanwhile leaves the complete, uncompacted recording."""
    if cfg.record_path is None or not cfg.record_path.is_file() or not cfg.recording.compact:
        return
    try:
        compact(cfg.record_path)
    except KeyboardInterrupt:
        print(f"compaction interrupted: {cfg.record_path} is complete but not compacted nor indexed; finish it "
              f"with: python main.py repair '{cfg.record_path}'", file=sys.stderr)


def stop_hook(hooks: list[SessionHook]) -> StopHook:
    """The clean-stop hook of ``hooks`` (to pass to :func:`app.session.stop.install`)."""
    return next(h for h in hooks if isinstance(h, StopHook))

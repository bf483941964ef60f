"""Command line: ``python main.py [run flags]`` runs a session; ``python main.py SUBCOMMAND ...`` runs a tool.

Subcommands are a registry (``SUBCOMMANDS``) of ``main(argv) -> int`` functions, lazy like every plugin family.
The session's flags are parsed in two phases (:mod:`app.cli.parser`).
"""

from __future__ import annotations

import os
import shlex
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from app.cli.parser import parse_config
from app.core.config import SessionConfig
from app.core.errors import ConfigError, DisplayError, HmmError
from app.core.registry import Registry

if TYPE_CHECKING:
    from app.session.hooks import SessionHook
    from drivers.base import Driver


def _bench(argv: list[str]) -> int:
    from app.tools.bench import BENCHMARKS, run_bench

    if not argv or argv[0] in ("-h", "--help"):
        print(f"usage: python main.py bench NAME [options]; NAME is one of: {', '.join(BENCHMARKS.names())}")
        return 0 if argv else 2
    return run_bench(argv[0], argv[1:])


def _emulate(argv: list[str]) -> int:
    from drivers import emulators, run_emulator

    names = emulators()
    if not argv or argv[0] not in names:
        print(f"usage: python main.py emulate NAME [options]; NAME is one of: {', '.join(names)}")
        return 0 if argv and argv[0] in ("-h", "--help") else 2
    return run_emulator(argv[0], argv[1:])


SUBCOMMANDS: Registry[Callable[[list[str]], int]] = Registry("subcommand")
SUBCOMMANDS.register("bench", _bench)
SUBCOMMANDS.register("emulate", _emulate)
SUBCOMMANDS.register("report", "app.tools.report:main")
SUBCOMMANDS.register("repair", "app.recording.repair:main")
SUBCOMMANDS.register("review", "app.operator.review:main")
SUBCOMMANDS.register("sweep", "app.tools.sweep.main:main")
SUBCOMMANDS.register("serve", "app.cli.remote:serve")
SUBCOMMANDS.register("station", "app.cli.remote:station")
SUBCOMMANDS.register("study", "app.tools.study.main:main")


def has_display() -> bool:
    """True when a window can be opened (X11 or Wayland)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def config_from_args(argv: list[str]) -> SessionConfig:
    """Parse and validate a session command line into a SessionConfig (``--help`` prints help and exits)."""
    cfg = parse_config(argv, tuple(SUBCOMMANDS.names()))
    if not cfg.headless and not has_display():
        raise DisplayError("interactive mode needs a display and none was found (DISPLAY is unset); "
                           "run with --headless, or start an X server")
    return cfg


def _shown(value: float | None, spec: str) -> str:
    """``value`` formatted with ``spec``, or "n/a" for a metric a short session could not measure."""
    return "n/a" if value is None else format(value, spec)


def check_session_outputs(cfg: SessionConfig) -> None:
    """Refuse unwritable or clashing outputs, outputs over inputs, and an existing recording without
    ``--overwrite``, before anything opens (see :mod:`app.recording.outputs`)."""
    from app.actuation.actuators.config import HydraulicConfig
    from app.core.command_log import default_log_path, resolve_log_path
    from app.recording.outputs import check_outputs
    from app.session.output_guard import check_space
    from drivers.replay import ReplayConfig

    log = cfg.recording.commands_out
    if log is None and cfg.record_path is not None:
        log = default_log_path(cfg.record_path)
    inputs: dict[str, Path | None] = {"--urdf": cfg.urdf}
    if isinstance(cfg.driver_config, ReplayConfig) and cfg.driver_config.replay_from is not None:
        inputs["--replay-from"] = Path(cfg.driver_config.replay_from)
        inputs["--replay-from (its command log)"] = resolve_log_path(Path(cfg.driver_config.replay_from))
    if isinstance(cfg.actuator_config, HydraulicConfig) and cfg.actuator_config.config_path is not None:
        inputs["--hydraulics-config"] = Path(cfg.actuator_config.config_path)
    check_outputs({"--record": cfg.record_path, "--commands-out": log, "--metrics-out": cfg.metrics_path}, inputs,
                  overwrite=cfg.recording.overwrite, existing_refused=("--record", "--commands-out"))
    full = check_space({"--record": cfg.record_path, "--commands-out": log})
    if full is not None:
        raise ConfigError(full)


def check_replay(cfg: SessionConfig) -> None:
    """With ``--driver replay``: refuse a command log recorded in another world, at other rates or on an arm
    with another joint count (a one-line error naming the flag; :func:`drivers.replay.check_header`)."""
    from drivers.replay import ReplayConfig, check_header

    if not isinstance(cfg.driver_config, ReplayConfig) or cfg.driver_config.replay_from is None:
        return
    from app.core.command_log import read_log
    from app.robot.robot_model import RobotModel

    source = Path(cfg.driver_config.replay_from)
    session = {"world": cfg.world, "loop_hz": cfg.loop_hz, "poll_hz": cfg.poll_hz}
    check_header(read_log(source), source, session, RobotModel(cfg.urdf, cfg.tool_link).n)


def run_session(cfg: SessionConfig, driver: Driver | None = None, hooks: list[SessionHook] | None = None) -> dict:
    """Run one session, write its metrics file, print a summary. ``driver`` replaces the one ``cfg`` names and
    ``hooks`` those :func:`~app.operator.hooks.build_hooks` assembles (``serve`` passes both)."""
    from app.operator.hooks import build_hooks, finish_recording, stop_hook
    from app.recording.outputs import OutputLock, write_json_atomic
    from app.session import stop as shutdown
    from app.session.loop import Session

    check_session_outputs(cfg)
    check_replay(cfg)
    lock = OutputLock(cfg.record_path) if cfg.record_path is not None else None  # one session per recording
    try:
        hooks = build_hooks(cfg) if hooks is None else hooks
        previous = shutdown.install(stop_hook(hooks))  # SIGINT/SIGTERM end the session after the current tick
        try:
            with Session(cfg, driver=driver, hooks=hooks) as session:
                metrics = session.run()
            if session.output_error is not None:  # a disk filled (the run ended there) or the recording's end
                metrics.update(output_error=session.output_error, end_reason="output_error")
            if cfg.metrics_path is not None:  # written before compacting, so a signal there still leaves metrics
                write_json_atomic(cfg.metrics_path, metrics)
            if session.output_error is None:
                finish_recording(cfg)  # compacts the .rrd in place unless --no-compact
        finally:
            shutdown.restore(previous)
    finally:
        if lock is not None:
            lock.close()
    track = metrics["twist_tracking"]
    print(f"{cfg.world}/{cfg.driver}/{cfg.resolver}/{cfg.actuators}: {metrics['sim_time_s']:.2f} s simulated in "
          f"{metrics['wall_time_s']:.2f} s ({_shown(metrics['real_time_factor'], '.1f')}x real time), "
          f"{metrics['control_ticks']} ticks, end: {metrics['end_reason']}")
    if track["mean_cosine"] is not None:
        print(f"twist tracking: mean cosine {_shown(track['mean_cosine'], '.5f')}, off-axis ratio "
              f"{_shown(track['off_axis_ratio'], '.4f')}; peak joint speed "
              f"{_shown(100 * metrics['max_joint_speed_ratio'], '.0f')}% of limit; "
              f"rejected commands {metrics['rejected_commands']}")
    if cfg.world != "empty":
        print(f"task: success {metrics['success']}, completion {_shown(metrics['completion_time_s'], '.2f')} s, "
              f"time to grasp {_shown(metrics['time_to_grasp_s'], '.2f')} s, tool path "
              f"{_shown(metrics['tool_path_m'], '.2f')} m, collisions {metrics['collisions']}, peak contact "
              f"{_shown(metrics['peak_contact_force_N'], '.0f')} N, drops {metrics['drops']}")
    if cfg.metrics_path is not None:
        print(f"metrics: {cfg.metrics_path}")
    if cfg.record_path is not None:
        print(f"recording: {cfg.record_path}  (open it with: rerun {shlex.quote(str(cfg.record_path))})")
    return metrics


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``python main.py``."""
    argv = sys.argv[1:] if argv is None else argv
    try:
        if argv and argv[0] in SUBCOMMANDS:
            return int(SUBCOMMANDS.get(argv[0])(argv[1:]))
        metrics = run_session(config_from_args(argv))
    except HmmError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # a signal before the session started
        return 130
    if metrics.get("output_error"):  # the outputs up to the failure and the metrics were kept
        print(f"error: {metrics['output_error']}", file=sys.stderr)
        return 1
    return 130 if metrics["end_reason"] == "interrupted" else 0  # stopped by a signal: complete outputs, exit 130

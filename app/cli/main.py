"""Command line: ``python main.py [run flags]`` runs a session; ``python main.py SUBCOMMAND ...`` runs a tool.

Subcommands are a dict lookup (``SUBCOMMANDS``): each maps to a ``main(argv) -> int`` function.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import sys
from collections.abc import Callable
from pathlib import Path

from app.actuation.actuators import ACTUATORS
from app.actuation.controllers import CONTROLLERS
from app.control.resolvers import RESOLVERS
from app.core.config import DEFAULT_URDF, SessionConfig
from app.core.errors import DisplayError, HmmError
from app.operator.hooks import add_arguments as add_feedback_arguments
from app.session import grasp
from drivers import DRIVER_MODULES, driver_names, get_driver_plugin
from worlds import WORLD_MODULES, get_world_plugin, world_names


def _bench(argv: list[str]) -> int:
    from app.tools.bench import BENCH_MODULES, run_bench

    if not argv or argv[0] in ("-h", "--help"):
        print(f"usage: python main.py bench NAME [options]; NAME is one of: {', '.join(BENCH_MODULES)}")
        return 0 if argv else 2
    return run_bench(argv[0], argv[1:])


def _emulate(argv: list[str]) -> int:
    emulators = {"master-arm": "drivers.master_arm.emulator", "phone": "drivers.phone.emulator"}
    if not argv or argv[0] not in emulators:
        print(f"usage: python main.py emulate NAME [options]; NAME is one of: {', '.join(emulators)}")
        return 0 if argv and argv[0] in ("-h", "--help") else 2
    return int(importlib.import_module(emulators[argv[0]]).main(argv[1:]))


def _tool(module: str) -> Callable[[list[str]], int]:
    """A subcommand whose module defines ``main(argv) -> int`` (imported when used)."""
    return lambda argv: int(importlib.import_module(module).main(argv))


SUBCOMMANDS: dict[str, Callable[[list[str]], int]] = {
    "bench": _bench, "emulate": _emulate, "report": _tool("app.tools.report"), "repair": _tool("app.recording.repair"),
    "review": _tool("app.operator.review")}


def _floats(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers [rad], got {text!r}") from None


def build_parser() -> argparse.ArgumentParser:
    """The session parser, with every registered plugin's flags."""
    p = argparse.ArgumentParser(
        prog="python main.py",
        description="Teleoperate a simulated 7-axis hydraulic manipulator. Subcommands: "
        + ", ".join(f"'{name} ...'" for name in SUBCOMMANDS) + ".",
        epilog=f"worlds: {', '.join(world_names())}; drivers: {', '.join(driver_names())}; "
        f"resolvers: {', '.join(RESOLVERS.names())}; actuators: {', '.join(ACTUATORS.names())}",
    )
    p.add_argument("--world", default="empty", help=f"task world ({', '.join(world_names())})")
    p.add_argument("--driver", default="scripted", help=f"operator interface ({', '.join(driver_names())})")
    p.add_argument("--resolver", default="seed", help=f"redundancy resolver ({', '.join(RESOLVERS.names())})")
    p.add_argument("--actuators", default="hydraulic",
                   help=f"actuator backend ({', '.join(ACTUATORS.names())}; default hydraulic)")
    p.add_argument("--controller", default="damped",
                   help=f"joint controller of the hydraulic backend ({', '.join(CONTROLLERS.names())}; default "
                   "damped: velocity feedforward, observer feedback, active pressure damping)")
    p.add_argument("--control-hz", type=float, default=200.0,
                   help="joint controller sampling rate [Hz], independent of the physics rate (default 200)")
    p.add_argument("--hydraulics-config", type=Path, default=None, metavar="TOML",
                   help="hydraulics parameters merged over app/actuation/hydraulics/defaults.toml")
    p.add_argument("--hydraulic-model", choices=["simple", "pressure", "full"], default=None,
                   help="valve-actuator model of --actuators hydraulic (default: the config's, full)")
    p.add_argument("--sigma-slow", type=float, default=0.05,
                   help="sigma_min of J below which motion toward a singularity slows (default 0.05)")
    p.add_argument("--sigma-stop", type=float, default=0.01,
                   help="sigma_min of J at which motion toward a singularity stops (default 0.01)")
    p.add_argument("--limit-margin", type=float, default=0.01, metavar="RAD",
                   help="distance [rad] kept from every joint limit (default 0.01)")
    p.add_argument("--headless", action="store_true", help="no windows; run as fast as possible")
    p.add_argument("--gui", action="store_true", help="open PyBullet's GUI (interactive mode)")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="session length [s] (default: until the driver finishes; 60 s cap headless)")
    p.add_argument("--record", type=Path, default=None, metavar="PATH", help="write a Rerun .rrd recording")
    p.add_argument("--metrics-out", type=Path, default=None, metavar="FILE", help="write the metrics JSON")
    p.add_argument("--urdf", type=Path, default=DEFAULT_URDF, help="arm URDF (default urdf/hmm_arm.urdf)")
    p.add_argument("--tool-link", default="tool", help="the URDF link the resolver controls (default tool)")
    p.add_argument("--home", type=_floats, default=None, metavar="Q1,Q2,...", help="home pose [rad]")
    p.add_argument("--seed", type=int, default=0, help="RNG seed for the world and sensor noise")
    p.add_argument("--physics-hz", type=float, default=1000.0, help="physics rate [Hz] (default 1000)")
    p.add_argument("--loop-hz", type=float, default=100.0, help="command/resolver rate [Hz] (default 100)")
    p.add_argument("--poll-hz", type=float, default=100.0, help="driver poll rate [Hz] (default 100)")
    p.add_argument("--max-linear", type=float, default=0.25, metavar="M_S",
                   help="tool speed [m/s] of a full-scale command (default 0.25)")
    p.add_argument("--max-angular", type=float, default=0.5, metavar="RAD_S",
                   help="tool rotation speed [rad/s] of a full-scale command (default 0.5)")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar of headless runs")
    grasp.add_arguments(p)
    add_feedback_arguments(p)
    for plugin in [get_driver_plugin(name) for name in DRIVER_MODULES] + [get_world_plugin(n) for n in WORLD_MODULES]:
        if plugin.add_arguments is not None:
            plugin.add_arguments(p)
    return p


def has_display() -> bool:
    """True when a window can be opened (X11 or Wayland)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def config_from_args(args: argparse.Namespace) -> SessionConfig:
    """Validate the parsed flags into a SessionConfig (plugin names are checked by their registries)."""
    if not args.headless and not has_display():
        raise DisplayError("interactive mode needs a display and none was found (DISPLAY is unset); "
                           "run with --headless, or start an X server")
    duration = args.duration if args.duration is not None else (60.0 if args.headless else None)
    return SessionConfig(world=args.world, driver=args.driver, resolver=args.resolver, actuators=args.actuators,
                         controller=args.controller, control_hz=args.control_hz, urdf=args.urdf,
                         tool_link=args.tool_link, home=args.home, physics_hz=args.physics_hz,
                         loop_hz=args.loop_hz, poll_hz=args.poll_hz, max_linear_mps=args.max_linear,
                         max_angular_radps=args.max_angular, duration_s=duration, headless=args.headless,
                         gui=args.gui, seed=args.seed, record_path=args.record, metrics_path=args.metrics_out,
                         progress=not args.no_progress, extra=args)


def run_session(cfg: SessionConfig) -> dict:
    """Run one session, write its metrics file, print a summary."""
    from app.session.loop import Session
    RESOLVERS.get(cfg.resolver)  # fail on unknown names before any window or client opens
    ACTUATORS.get(cfg.actuators)
    get_world_plugin(cfg.world)
    get_driver_plugin(cfg.driver)
    if cfg.actuators == "hydraulic":
        CONTROLLERS.get(cfg.controller)
    from app.operator.hooks import build_hooks, finish_recording, stop_hook
    from app.session import stop as shutdown

    hooks = build_hooks(cfg)
    previous = shutdown.install(stop_hook(hooks))  # SIGINT/SIGTERM end the session after the current tick
    try:
        with Session(cfg, hooks=hooks) as session:
            metrics = session.run()
        if cfg.metrics_path is not None:  # written before compacting, so a signal there still leaves metrics
            cfg.metrics_path.parent.mkdir(parents=True, exist_ok=True)
            cfg.metrics_path.write_text(json.dumps(metrics, indent=2) + "\n")
        finish_recording(cfg)  # compacts the .rrd in place unless --no-compact
    finally:
        shutdown.restore(previous)
    track = metrics["twist_tracking"]
    print(f"{cfg.world}/{cfg.driver}/{cfg.resolver}/{cfg.actuators}: {metrics['sim_time_s']:.2f} s simulated in "
          f"{metrics['wall_time_s']:.2f} s ({metrics['real_time_factor']:.1f}x real time), "
          f"{metrics['control_ticks']} ticks, end: {metrics['end_reason']}")
    if track["mean_cosine"] is not None:
        print(f"twist tracking: mean cosine {track['mean_cosine']:.5f}, off-axis ratio {track['off_axis_ratio']:.4f}; "
              f"peak joint speed {100 * metrics['max_joint_speed_ratio']:.0f}% of limit; "
              f"rejected commands {metrics['rejected_commands']}")
    if cfg.world != "empty":
        print(f"task: success {metrics['success']}, completion {metrics['completion_time_s']} s, time to grasp "
              f"{metrics['time_to_grasp_s']} s, tool path {metrics['tool_path_m']:.2f} m, collisions "
              f"{metrics['collisions']}, peak contact {metrics['peak_contact_force_N']:.0f} N, "
              f"drops {metrics['drops']}")
    if cfg.metrics_path is not None:
        print(f"metrics: {cfg.metrics_path}")
    if cfg.record_path is not None:
        print(f"recording: {cfg.record_path}  (open it with: rerun {cfg.record_path})")
    return metrics


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``python main.py``."""
    argv = sys.argv[1:] if argv is None else argv
    try:
        if argv and argv[0] in SUBCOMMANDS:
            return SUBCOMMANDS[argv[0]](argv[1:])
        args = build_parser().parse_args(argv)
        run_session(config_from_args(args))
    except HmmError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # a signal before the session started
        return 130
    return 0

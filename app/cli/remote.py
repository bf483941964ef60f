"""``python main.py serve`` and ``python main.py station``: the two ends of a remote session (docs/remote.md).

``serve [--listen ENDPOINTS] [session flags]`` parses an ordinary session command line with ``--driver remote``
(``--listen``/``--connect`` are ``--remote-listen``/``--remote-connect``), paced to the wall clock with no console,
and runs it with the serving hook before the clean-stop hook. ``station --connect ENDPOINTS --driver NAME [driver
flags] [station flags]`` builds the chosen driver from the served session's description and runs the station.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import secrets
import signal
import sys
import threading
from pathlib import Path
from types import FrameType

import numpy as np

from app.cli.flags import add_settings, build_settings
from app.cli.main import has_display, run_session
from app.cli.parser import parse_config
from app.core.errors import ConfigError
from drivers import DRIVERS

SERVE_FLAGS = {"--listen": "--remote-listen", "--connect": "--remote-connect"}


def _translate(argv: list[str]) -> list[str]:
    out = []
    for token in argv:
        flag, eq, value = token.partition("=")
        out.append(SERVE_FLAGS.get(flag, flag) + eq + value if flag in SERVE_FLAGS else token)
    return out


def serve(argv: list[str]) -> int:
    """The simulator side (module docstring)."""
    for token in argv:
        flag = token.partition("=")[0]
        if flag == "--driver":
            raise ConfigError("serve always runs --driver remote; pick the operator's driver on the station")
        if flag == "--headless":
            raise ConfigError("serve always runs paced to the wall clock with no windows; drop --headless")
    if any(t in ("-h", "--help") for t in argv):
        print("python main.py serve [--listen ENDPOINTS] [--remote-session ID] [session flags]: the simulator of a "
              "remote session (docs/remote.md); --listen/--connect stand for --remote-listen/--remote-connect.\n")
    cfg = parse_config([*_translate(argv), "--driver", "remote"])
    cfg = dataclasses.replace(cfg, console=dataclasses.replace(cfg.console, enabled=False))
    from app.operator.cameras.hook import CameraHook
    from app.operator.hooks import build_hooks
    from app.remote.publisher import ServeHook
    from drivers.remote.driver import RemoteDriver

    driver = RemoteDriver(cfg.driver_config)
    hooks = build_hooks(cfg)
    cameras = next((h for h in hooks if isinstance(h, CameraHook)), None)
    hooks.insert(len(hooks) - 1, ServeHook(driver, cameras))  # after the cameras, before the clean stop
    where = ", ".join(driver.settings.link.listen + driver.settings.link.connect)
    print(f"serving {cfg.world} on {where} (session {driver.settings.session_id}); start a station with: "
          f"python main.py station --connect ENDPOINT --remote-session {driver.settings.session_id} --driver NAME",
          flush=True)
    metrics = run_session(cfg, driver, hooks)
    return 130 if metrics["end_reason"] == "interrupted" else 0


def _station_parser(driver: str | None) -> argparse.ArgumentParser:
    from app.remote.station import StationConfig

    p = argparse.ArgumentParser(prog="python main.py station", allow_abbrev=False,
                                description="The operator side of a remote session: runs any driver and steers "
                                "'python main.py serve' over Zenoh (docs/remote.md). Typed lines on stdin: estop, "
                                "reset, release, claim, quit.")
    names = ", ".join(n for n in DRIVERS.names() if n != "remote")
    p.add_argument("--driver", required=True, help=f"operator interface ({names})")
    add_settings(p, StationConfig)
    cls = DRIVERS.config_class(driver) if driver else None
    if cls is not None:
        add_settings(p, cls, title=f"{cls.TITLE or driver} (--driver {driver})")
    return p


def _read_requests(station: object) -> None:
    """Operator requests typed on stdin, one per line, queued for the station's loop."""
    for line in sys.stdin:
        if line.strip():
            station.requests.append(line.strip().lower())


def station(argv: list[str]) -> int:
    """The operator side (module docstring)."""
    from app.core.remote.keys import KeySpace
    from app.remote.link import StationLink
    from app.remote.station import Station, StationConfig
    from app.session.injection import InjectedDriver
    from drivers.base import DriverContext

    first = argparse.ArgumentParser(add_help=False, allow_abbrev=False)
    first.add_argument("--driver")
    name = first.parse_known_args(argv)[0].driver
    if name == "remote":
        raise ConfigError("the station runs the operator's own driver (keyboard, gamepad, scripted, ...), not remote")
    if name is not None:
        DRIVERS.require(name)
    args = _station_parser(name).parse_args(argv)
    cfg: StationConfig = build_settings(StationConfig, args, station=args.station_name or
                                        f"station-{secrets.token_hex(3)}")
    cls = DRIVERS.config_class(name)
    driver_config = build_settings(cls, args) if cls is not None else None
    if not cfg.headless and not has_display():
        raise ConfigError("the station console needs a display (DISPLAY is unset); run with --headless")
    inj = cfg.injection

    def make_driver(info: object) -> object:
        ctx = DriverContext(info.joint_names, np.array(info.lower), np.array(info.upper), np.array(info.home),
                            info.waypoints, driver_config)
        device = DRIVERS.get(name).make(ctx)
        if not inj.active:
            return device
        return InjectedDriver(device, inj.delay_ms / 1e3, inj.jitter_ms / 1e3, inj.loss, cfg.seed)

    link = StationLink(KeySpace(cfg.session_id), cfg.link, cfg.station)
    st = Station(link, cfg, make_driver, sys.stdout)
    threading.Thread(target=_read_requests, args=(st,), daemon=True).start()

    def stop(signum: int, frame: FrameType | None) -> None:
        raise KeyboardInterrupt(signal.Signals(signum).name)

    previous = signal.signal(signal.SIGTERM, stop)
    try:
        summary = st.run()
    finally:
        signal.signal(signal.SIGTERM, previous)
    if cfg.summary_out is not None:
        Path(cfg.summary_out).write_text(json.dumps(summary, indent=2) + "\n")
    rt, lat = summary["round_trip_s"], summary["input_to_valve_s"]
    ms = lambda v: "n/a" if v is None else f"{1e3 * v:.1f} ms"  # noqa: E731
    print(f"station {cfg.station}: {summary['end_reason']}; {summary['commands_sent']} commands sent, "
          f"{summary['states']} states received; round trip p50 {ms(rt['p50'])} p99 {ms(rt['p99'])}; "
          f"input to valve p50 {ms(lat['p50'])} p99 {ms(lat['p99'])}", flush=True)
    return 130 if summary["end_reason"] == "interrupted" else 0

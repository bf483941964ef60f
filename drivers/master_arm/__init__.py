"""``--driver master_arm``: a kinematically equivalent master arm read over serial (seed sections 4.4.3, 4.6.2).

Protocol: :mod:`drivers.master_arm.protocol`; emulator: ``python main.py emulate master-arm``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from app.core.errors import ConfigError
from drivers.base import Driver, DriverContext, DriverPlugin


def _create(ctx: DriverContext) -> Driver:
    from drivers.master_arm.driver import MasterArmDriver

    args = ctx.args
    port = getattr(args, "serial_port", None)
    if not port:
        raise ConfigError("--driver master_arm needs --serial-port PORT (e.g. /dev/ttyACM0, or the port that "
                          "`python main.py emulate master-arm` prints)")
    baud = getattr(args, "baud", 115200)
    if not isinstance(baud, int) or baud <= 0:
        raise ConfigError(f"--baud must be a positive number of bit/s, got {baud!r}")
    calibration = getattr(args, "calibration", None)
    return MasterArmDriver(ctx.joint_names, ctx.lower, ctx.upper, ctx.home, port=port, baud=baud,
                           calibration_path=None if calibration is None else Path(calibration),
                           recalibrate=bool(getattr(args, "recalibrate", False)),
                           watchdog_s=getattr(args, "master_watchdog", 0.1))


def _add_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("master_arm driver")
    g.add_argument("--serial-port", metavar="PORT",
                   help="master arm serial port or pyserial URL (/dev/ttyACM0, socket://HOST:PORT, or the pty "
                        "`python main.py emulate master-arm` prints)")
    g.add_argument("--baud", type=int, default=115200, metavar="N", help="serial rate [bit/s] (default 115200)")
    g.add_argument("--calibration", type=Path, default=None, metavar="FILE",
                   help="master-arm calibration JSON: reused if it exists, else captured at start and saved here")
    g.add_argument("--recalibrate", action="store_true",
                   help="capture a new zero (hold the master at the slave's start pose) even if --calibration exists")
    g.add_argument("--master-watchdog", type=float, default=0.1, metavar="S",
                   help="no motion after this long [s] without valid frames or encoder words (default 0.1)")


PLUGIN = DriverPlugin(name="master_arm", summary="serial master arm (7 AS5040 encoders, COBS+CRC frames)",
                      create=_create, add_arguments=_add_arguments)

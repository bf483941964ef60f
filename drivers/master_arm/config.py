"""Settings of the master-arm driver (``--master-*``)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from app.core.settings import Settings, setting


@dataclass(frozen=True)
class MasterArmConfig(Settings):
    """Serial link, calibration file and watchdog of the master arm."""

    TITLE = "master_arm driver"
    port: str | None = setting(None, "--master-port", "master arm serial port or pyserial URL (/dev/ttyACM0, "
                               "socket://HOST:PORT, or the pty `python main.py emulate master-arm` prints)",
                               aliases=("--serial-port",), metavar="PORT")
    baud: int = setting(115200, "--master-baud", "serial rate", unit="bit/s", gt=0, le=10_000_000,
                        aliases=("--baud",))
    calibration: Path | None = setting(None, "--master-calibration", "master-arm calibration JSON: reused if it "
                                       "exists, else captured at start and saved here", aliases=("--calibration",))
    recalibrate: bool = setting(False, "--master-recalibrate", "capture a new zero (hold the master at the slave's "
                                "start pose) even if --master-calibration exists", aliases=("--recalibrate",))
    watchdog_s: float = setting(0.1, "--master-watchdog", "no motion after this long without valid frames or "
                                "encoder words", unit="s", gt=0, le=2)

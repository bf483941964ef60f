"""Settings of the master-arm driver (``--master-*``)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from app.core.settings import Settings, setting


@dataclass(frozen=True)
class MasterArmConfig(Settings):
    """Serial link, calibration file and watchdog of the master arm; its downlink and force-feedback law
    (:mod:`drivers.master_arm.force_feedback`)."""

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
    downlink_hz: float = setting(50.0, "--master-downlink-hz", "LED and force-feedback frames sent to the master "
                                 "arm per second at most", unit="Hz", gt=0, le=1000)
    force_feedback: bool = setting(True, "--master-no-force-feedback", "send no force-feedback commands (the LEDs "
                                   "and flags still go down)")
    ff_wall_deg: float = setting(10.0, "--master-ff-wall", "virtual walls begin this far inside each slave joint "
                                 "limit", unit="deg", gt=0, le=90)
    ff_stiffness: float = setting(3.0, "--master-ff-stiffness", "spring rate of the walls", unit="N m/rad", ge=0,
                                  le=1000)
    ff_damping: float = setting(0.05, "--master-ff-damping", "damping of the walls against motion into them",
                                unit="N m s/rad", ge=0, le=100)
    ff_contact_scale: float = setting(0.001, "--master-ff-contact-scale", "master torque per slave joint torque of "
                                      "the contact wrench mapped through J^T (0: walls only)", ge=0, le=1)
    ff_max_torque: float = setting(0.5, "--master-ff-max-torque", "force-feedback saturation per joint (the "
                                   "firmware's full PWM)", unit="N m", gt=0, le=100)

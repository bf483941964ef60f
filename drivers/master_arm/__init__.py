"""``--driver master_arm``: a kinematically equivalent master arm read over serial (seed sections 4.4.3, 4.6.2).

Protocol: :mod:`drivers.master_arm.protocol`; emulator: ``python main.py emulate master-arm``.
"""

from __future__ import annotations

from app.core.errors import ConfigError
from drivers.base import Driver, DriverContext, DriverPlugin
from drivers.master_arm.config import MasterArmConfig

__all__ = ["PLUGIN", "MasterArmConfig"]


def _create(ctx: DriverContext) -> Driver:
    from drivers.master_arm.driver import MasterArmDriver
    from drivers.master_arm.force_feedback import ForceFeedbackLaw

    cfg: MasterArmConfig = ctx.config
    if not cfg.port:
        raise ConfigError("--driver master_arm needs --master-port PORT (e.g. /dev/ttyACM0, or the port that "
                          "`python main.py emulate master-arm` prints)")
    law = ForceFeedbackLaw(cfg.ff_wall_deg, cfg.ff_stiffness, cfg.ff_damping, cfg.ff_contact_scale, cfg.ff_max_torque,
                           enabled=cfg.force_feedback)
    return MasterArmDriver(ctx.joint_names, ctx.lower, ctx.upper, ctx.home, port=cfg.port, baud=cfg.baud,
                           calibration_path=cfg.calibration, recalibrate=cfg.recalibrate, watchdog_s=cfg.watchdog_s,
                           force_feedback=law, downlink_hz=cfg.downlink_hz)


PLUGIN = DriverPlugin(name="master_arm", summary="serial master arm (7 AS5040 encoders, COBS+CRC frames)",
                      create=_create, config_class=MasterArmConfig, emulator="drivers.master_arm.emulator:main")

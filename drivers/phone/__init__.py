"""``--driver phone``: an Android device's gravity and orientation over UDP (seed sections 4.4.5, 4.6.4).

Packets: :mod:`drivers.phone.packets` (project format), :mod:`drivers.phone.apps` (SensaGram, Sensorstream);
mapping: :mod:`drivers.phone.mapping`; emulator: ``python main.py emulate phone --to HOST:PORT``.
"""

from __future__ import annotations

from drivers.base import Driver, DriverContext, DriverPlugin
from drivers.phone.config import PhoneConfig

__all__ = ["PLUGIN", "PhoneConfig"]


def _create(ctx: DriverContext) -> Driver:
    from drivers.phone.downlink import StatusSchedule
    from drivers.phone.driver import PhoneDriver

    cfg: PhoneConfig = ctx.config
    status = StatusSchedule(rate_hz=cfg.status_hz, limit_vibrate_ms=cfg.vibrate_limit_ms,
                            contact_vibrate_ms=cfg.vibrate_contact_ms)
    return PhoneDriver(bind=cfg.bind, port=cfg.port,
                       pair_key=None if cfg.pair_key is None else cfg.pair_key.encode("utf-8"),
                       mapping=cfg.mapping, orientation_gain=cfg.orientation_gain, watchdog_s=cfg.watchdog_s,
                       status=status)


PLUGIN = DriverPlugin(name="phone", summary="Android phone over UDP (gravity + orientation + on-screen buttons)",
                      create=_create, config_class=PhoneConfig, emulator="drivers.phone.emulator:main")

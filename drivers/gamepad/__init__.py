"""``--driver gamepad``: any SDL game controller as the seed's two-handed Joystick Interface (Mk II).

``--gamepad-mapping mk2|mk1|FILE`` picks the layout (shipped TOML files in this package; see ``mk2.toml`` for
the schema). The signal chain, safety rules and feedback are described in :mod:`drivers.gamepad.driver` and
:mod:`drivers.gamepad.signal`. pygame is imported only when the driver connects.
"""

from __future__ import annotations

from drivers.base import DriverContext, DriverPlugin
from drivers.gamepad.config import DEFAULT_MAPPING, GamepadConfig
from drivers.gamepad.driver import GamepadDriver
from drivers.gamepad.schema import load_mapping

__all__ = ["DEFAULT_MAPPING", "PLUGIN", "GamepadConfig", "GamepadDriver", "load_mapping"]


def _create(ctx: DriverContext) -> GamepadDriver:
    return GamepadDriver(load_mapping(ctx.config.mapping), ctx.joint_names)


PLUGIN = DriverPlugin(name="gamepad", summary="SDL game controller: two-handed task-space and joint jogging",
                      create=_create, config_class=GamepadConfig)

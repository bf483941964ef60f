"""``--world pin_place``: pick up a 6-inch drag pin and insert it through a double clevis on a wall.

The world is :mod:`worlds.pin_place.world` (imported when a session creates it); its settings are
:class:`~worlds.pin_place.config.PinConfig`.
"""

from __future__ import annotations

from worlds.base import World, WorldPlugin
from worlds.pin_place.config import PinConfig

__all__ = ["PLUGIN", "PinConfig"]


def _create(config: PinConfig) -> World:
    from worlds.pin_place.world import PinPlaceWorld

    return PinPlaceWorld(config)


PLUGIN = WorldPlugin(name="pin_place", summary="insert a 6-inch drag pin through a double clevis on a wall",
                     create=_create, config_class=PinConfig)

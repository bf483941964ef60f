"""``--world hoist_chain``: rotate a lower hoist chain's bottom link 180 degrees in a trunnion clevis.

The world is :mod:`worlds.hoist_chain.world` (imported when a session creates it); its settings are
:class:`~worlds.hoist_chain.config.ChainConfig`.
"""

from __future__ import annotations

from worlds.base import World, WorldPlugin
from worlds.hoist_chain.config import ChainConfig, LinkGeometry

__all__ = ["PLUGIN", "ChainConfig", "LinkGeometry"]


def _create(config: ChainConfig) -> World:
    from worlds.hoist_chain.world import HoistChainWorld

    return HoistChainWorld(config)


PLUGIN = WorldPlugin(name="hoist_chain", summary="rotate a 680 kg hoist chain's bottom link 180 deg in a clevis",
                     create=_create, config_class=ChainConfig)

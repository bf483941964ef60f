"""``--driver scripted``: a virtual operator driving the world's waypoint plan (:mod:`drivers.scripted.driver`).

This module stays light (it is imported for ``--help``); the driver, which needs the arm's kinematics, is
imported when a session creates it.
"""

from __future__ import annotations

from drivers.base import Driver, DriverContext, DriverPlugin
from drivers.scripted.config import ScriptedConfig

__all__ = ["PLUGIN", "ScriptedConfig"]


def _create(ctx: DriverContext) -> Driver:
    from drivers.scripted.driver import ScriptedDriver

    return ScriptedDriver(list(ctx.waypoints), ctx.config)


PLUGIN = DriverPlugin(name="scripted", summary="virtual operator driving the world's waypoint plan",
                      create=_create, config_class=ScriptedConfig)

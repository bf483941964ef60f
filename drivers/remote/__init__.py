"""``--driver remote``: operator commands from a station over Eclipse Zenoh (docs/remote.md).

The driver runs under ``python main.py serve``, which also publishes the state, events and camera frames a
station shows; the station is ``python main.py station``. The wire format is :mod:`app.core.remote`.
"""

from __future__ import annotations

from app.core.errors import ConfigError
from drivers.base import Driver, DriverContext, DriverPlugin
from drivers.remote.config import RemoteConfig

__all__ = ["PLUGIN", "RemoteConfig"]


def _create(ctx: DriverContext) -> Driver:
    raise ConfigError("--driver remote runs under 'python main.py serve' (it publishes the state, feedback and "
                      "camera frames a station shows); run: python main.py serve --listen tcp/0.0.0.0:7447 ...")


PLUGIN = DriverPlugin(name="remote", summary="a remote operator station over Zenoh (python main.py serve)",
                      create=_create, config_class=RemoteConfig)

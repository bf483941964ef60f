"""Driver plugins by name. Each module defines ``PLUGIN: DriverPlugin``; import is lazy (dict lookup)."""

from __future__ import annotations

from app.core.registry import import_plugin
from drivers.base import DriverPlugin

DRIVER_MODULES: dict[str, str] = {
    "scripted": "drivers.scripted",
    "keyboard": "drivers.keyboard",
    "gamepad": "drivers.gamepad",
    "spacemouse": "drivers.spacemouse",
    "master_arm": "drivers.master_arm",
    "phone": "drivers.phone",
    "replay": "drivers.replay",
}


def get_driver_plugin(name: str) -> DriverPlugin:
    """The plugin registered as ``name``; UnknownNameError lists the valid names."""
    return import_plugin("driver", DRIVER_MODULES, name)


def driver_names() -> list[str]:
    """Names of every registered driver."""
    return list(DRIVER_MODULES)

"""World plugins by name. Each module defines ``PLUGIN: WorldPlugin``; import is lazy (dict lookup)."""

from __future__ import annotations

from app.core.registry import import_plugin
from worlds.base import WorldPlugin

WORLD_MODULES: dict[str, str] = {
    "empty": "worlds.empty",
    "pin_place": "worlds.pin_place",
    "hoist_chain": "worlds.hoist_chain",
}


def get_world_plugin(name: str) -> WorldPlugin:
    """The plugin registered as ``name``; UnknownNameError lists the valid names."""
    return import_plugin("world", WORLD_MODULES, name)


def world_names() -> list[str]:
    """Names of every registered world."""
    return list(WORLD_MODULES)

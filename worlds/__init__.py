"""World plugins by name. Each module defines ``PLUGIN: WorldPlugin``; the registry imports it on first use."""

from __future__ import annotations

from app.core.registry import Registry
from worlds.base import WorldPlugin

WORLD_MODULES: dict[str, str] = {
    "empty": "worlds.empty",
    "pin_place": "worlds.pin_place",
    "hoist_chain": "worlds.hoist_chain",
}
WORLDS: Registry[WorldPlugin] = Registry("world", {name: f"{module}:PLUGIN" for name, module in WORLD_MODULES.items()},
                                         config_attr="config_class")


def get_world_plugin(name: str) -> WorldPlugin:
    """The plugin registered as ``name``; UnknownNameError lists the valid names."""
    return WORLDS.get(name)


def world_names() -> list[str]:
    """Names of every registered world (imports none of them)."""
    return WORLDS.names()

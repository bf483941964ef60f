"""Driver plugins by name. Each module defines ``PLUGIN: DriverPlugin``; the registry imports it on first use."""

from __future__ import annotations

from app.core.errors import UnknownNameError
from app.core.registry import Registry, load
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
DRIVERS: Registry[DriverPlugin] = Registry("driver", {name: f"{module}:PLUGIN" for name, module in
                                                      DRIVER_MODULES.items()}, config_attr="config_class")


def get_driver_plugin(name: str) -> DriverPlugin:
    """The plugin registered as ``name``; UnknownNameError lists the valid names."""
    return DRIVERS.get(name)


def driver_names() -> list[str]:
    """Names of every registered driver (imports none of them)."""
    return DRIVERS.names()


def emulators() -> dict[str, str]:
    """Emulator name (the driver's name with dashes) -> ``"module:main"``, from the drivers' plugins."""
    out = {}
    for name in DRIVERS:
        plugin = DRIVERS.get(name)
        if plugin.emulator is not None:
            out[name.replace("_", "-")] = plugin.emulator
    return out


def run_emulator(name: str, argv: list[str]) -> int:
    """Run the emulator ``name`` (``emulate master-arm ...``) with its own options ``argv``."""
    available = emulators()
    if name not in available:
        raise UnknownNameError("emulator", name, available)
    return int(load(available[name])(argv))

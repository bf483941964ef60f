"""Settings of the gamepad driver (``--gamepad-*``)."""

from __future__ import annotations

from dataclasses import dataclass

from app.core.errors import ConfigError, UnknownNameError
from app.core.settings import Settings, setting
from drivers.gamepad.mapping import shipped_mappings
from drivers.gamepad.schema import resolve_mapping_path

DEFAULT_MAPPING = "mk2"


@dataclass(frozen=True)
class GamepadConfig(Settings):
    """Which layout binds the pad's controls (a shipped mapping name or a mapping .toml file)."""

    TITLE = "gamepad driver"
    mapping: str = setting(DEFAULT_MAPPING, "--gamepad-mapping", "gamepad layout: mk2 or mk1 (shipped; mk2: right "
                           "hand position, left hand orientation) or a mapping .toml file", aliases=("--mapping",),
                           metavar="NAME|FILE")

    def __post_init__(self) -> None:
        super().__post_init__()
        try:
            resolve_mapping_path(self.mapping)
        except UnknownNameError:
            raise ConfigError(f"--gamepad-mapping {self.mapping!r} is neither a shipped mapping "
                              f"({', '.join(shipped_mappings())}) nor an existing .toml file") from None

"""Settings of the hydraulic actuator backend (``--hydraulics-config``, ``--hydraulic-model``; its joint controller
and rate are session settings). Light on purpose: the CLI reads it for ``--help`` without importing the backend."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from app.core.errors import ConfigError
from app.core.settings import Settings, setting

HYDRAULIC_MODELS = ("simple", "pressure", "full")  # the names of app.actuation.hydraulics.MODELS


@dataclass(frozen=True)
class HydraulicConfig(Settings):
    """The hydraulics parameter file and the valve-actuator model."""

    TITLE = "hydraulic actuators"
    config_path: Path | None = setting(None, "--hydraulics-config", "hydraulics parameters merged over "
                                       "app/actuation/hydraulics/defaults.toml", metavar="TOML")
    model: str | None = setting(None, "--hydraulic-model", "valve-actuator model (default: the config's, full)",
                                choices=HYDRAULIC_MODELS)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.config_path is not None and not Path(self.config_path).is_file():
            what = "is a folder" if Path(self.config_path).is_dir() else "does not exist"
            raise ConfigError(f"--hydraulics-config {self.config_path} {what}; pass a TOML file")

"""Settings of the scripted operator (``--scripted-*``)."""

from __future__ import annotations

from dataclasses import dataclass

from app.core.settings import Settings, setting


@dataclass(frozen=True)
class ScriptedConfig(Settings):
    """Scripted operator settings: error [m] and [rad] at which the stick is fully deflected."""

    TITLE = "scripted driver"
    full_stick_at_m: float = setting(0.10, "--scripted-full-stick-m", "position error at which the scripted "
                                     "operator deflects the stick fully", unit="m", gt=0, le=10)
    full_stick_at_rad: float = setting(0.25, "--scripted-full-stick-rad", "orientation error for full deflection",
                                       unit="rad", gt=0, le=10)

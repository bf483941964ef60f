"""Actuator backends by ``--actuators`` name (lazy entries: listing them imports neither backend).

A factory takes the SessionConfig (seed, rates) and reads its backend's settings from ``cfg.actuator_config``;
an entry's ``config`` is that settings class (its fields are the backend's flags).
"""

from __future__ import annotations

from collections.abc import Callable

from app.actuation.actuators.base import Actuator, JointCommand
from app.core.registry import Registry

ACTUATORS: Registry[Callable[..., Actuator]] = Registry("actuator backend")
ACTUATORS.register("ideal", "app.actuation.actuators.ideal:IdealActuators.from_session")
ACTUATORS.register("hydraulic", "app.actuation.actuators.hydraulic:HydraulicActuators.from_session",
                   config="app.actuation.actuators.config:HydraulicConfig")

__all__ = ["ACTUATORS", "Actuator", "JointCommand"]

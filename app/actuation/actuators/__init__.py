"""Actuator backends by ``--actuators`` name."""

from __future__ import annotations

from collections.abc import Callable

from app.actuation.actuators.base import Actuator, JointCommand
from app.actuation.actuators.hydraulic import HydraulicActuators
from app.actuation.actuators.ideal import IdealActuators
from app.core.registry import Registry

# Factories take the SessionConfig (for controller name, rates, seed).
ACTUATORS: Registry[Callable[..., Actuator]] = Registry("actuator backend")
ACTUATORS.register("ideal", lambda cfg: IdealActuators())
ACTUATORS.register("hydraulic", HydraulicActuators.from_session)

__all__ = ["ACTUATORS", "Actuator", "JointCommand"]

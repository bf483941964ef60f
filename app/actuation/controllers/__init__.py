"""Joint controllers of the hydraulic backend, by ``--controller`` name (gains in the hydraulics config)."""

from __future__ import annotations

from typing import Any

from app.actuation.controllers.base import ControlInput, JointController, PlantTerms, StateEstimate, build_controller
from app.actuation.controllers.damped import DampedController
from app.actuation.controllers.linear import PidController, RateController, StateFeedbackController
from app.actuation.controllers.switching import BangBangController, SlidingModeController
from app.core.registry import Registry

CONTROLLERS: Registry[type[JointController]] = Registry("controller")
for _cls in (DampedController, RateController, PidController, StateFeedbackController, SlidingModeController,
             BangBangController):
    CONTROLLERS.register(_cls.name, _cls)


def make_controller(name: str, n: int, gains: dict[str, Any] | None = None) -> JointController:
    """The controller registered as ``name`` for n joints with ``gains`` (its config table; {} for defaults)."""
    return build_controller(CONTROLLERS.get(name), n, gains or {})


__all__ = ["CONTROLLERS", "ControlInput", "JointController", "PlantTerms", "StateEstimate", "make_controller"]

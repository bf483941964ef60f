"""Joint controllers of the hydraulic backend, by ``--controller`` name (gains in the hydraulics config)."""

from __future__ import annotations

from typing import Any

from app.actuation.controllers.base import ControlInput, JointController, PlantTerms, StateEstimate, build_controller
from app.core.registry import Registry

CONTROLLERS: Registry[type[JointController]] = Registry("controller", {
    "damped": "app.actuation.controllers.damped:DampedController",
    "rate": "app.actuation.controllers.linear:RateController",
    "pid": "app.actuation.controllers.linear:PidController",
    "state_feedback": "app.actuation.controllers.linear:StateFeedbackController",
    "sliding_mode": "app.actuation.controllers.switching:SlidingModeController",
    "bang_bang": "app.actuation.controllers.switching:BangBangController",
})


def make_controller(name: str, n: int, gains: dict[str, Any] | None = None) -> JointController:
    """The controller registered as ``name`` for n joints with ``gains`` (its config table; {} for defaults)."""
    return build_controller(CONTROLLERS.get(name), n, gains or {})


__all__ = ["CONTROLLERS", "ControlInput", "JointController", "PlantTerms", "StateEstimate", "make_controller"]

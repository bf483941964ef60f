"""Hydraulic actuation (the seed's Appendices A and B): valve-actuator models, joint couplings, parameters."""

from __future__ import annotations

from app.actuation.hydraulics.couplings import Transmission, joint_range, lever_arm, linkage_angle, linkage_stroke
from app.actuation.hydraulics.drives import Drives, arm_drives
from app.actuation.hydraulics.models import (
           MODELS,
           ActuatorArrays,
           FullModel,
           HydraulicModel,
           PressureModel,
           SimpleModel,
)
from app.actuation.hydraulics.params import DEFAULTS_PATH, DriveSpec, Linkage, drive_spec, load_config

__all__ = ["DEFAULTS_PATH", "MODELS", "ActuatorArrays", "DriveSpec", "Drives", "FullModel", "HydraulicModel",
           "Linkage", "PressureModel", "SimpleModel", "Transmission", "arm_drives", "drive_spec", "joint_range",
           "lever_arm", "linkage_angle", "linkage_stroke", "load_config"]

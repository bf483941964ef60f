"""The loop's own per-tick telemetry: entity paths and values of one row (README "Recording schema").

Hooks and stages add their own scalars to the same row (lights, task, cameras); the actuator's go under
``/telemetry/<key>``, the driver's raw inputs under ``/input/<driver>/<name>`` and its counters under
``/telemetry/driver/<driver>/<name>``.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from app.control.safety import SafetyResult
from app.core.command import OperatorCommand
from app.session.context import KinematicState

LIMITERS = ("", "nonfinite", "position", "velocity", "singularity")  # recorded index of each limiter name
LIMITER_COLOURS = ((150, 150, 150), (230, 40, 40), (255, 150, 40), (240, 220, 60), (180, 110, 240))  # as LIMITERS


def loop_scalars(kin: KinematicState, command: OperatorCommand, twist: np.ndarray, safety: SafetyResult,
                 candidate: int, n_locked: int) -> dict[str, np.ndarray]:
    """Joints, tool, command and resolver of one tick; ``n_locked`` is how many joints the seed resolver locks."""
    pose = kin.pose
    return {
        "/telemetry/joints/q": kin.q_true,
        "/telemetry/joints/qd": kin.qd_true,
        "/telemetry/joints/qd_command": safety.qd,
        "/telemetry/tool/pose": np.concatenate([pose.position, pose.quaternion_xyzw()]),
        "/telemetry/tool/twist": kin.achieved_twist,
        "/telemetry/command/twist": twist,
        "/telemetry/command/enable": np.array([float(command.enable)]),
        "/telemetry/resolver/locked_joint": np.array([float(candidate)]),
        "/telemetry/resolver/locked_joints": np.array([safety.info.get(f"locked_{k}", -1.0) for k in range(n_locked)]),
        "/telemetry/resolver/sigma_min": np.array([safety.sigma_min]),
        "/telemetry/resolver/manipulability": np.array([safety.manipulability]),
        "/telemetry/resolver/limiter": np.array([float(LIMITERS.index(safety.limiter))
                                                 if safety.limiter in LIMITERS else -1.0]),
    }


def prefixed(prefix: str, values: Mapping[str, float | np.ndarray]) -> dict[str, np.ndarray]:
    """``values`` under ``prefix/<key>``, each as a 1-D float array."""
    return {f"{prefix}/{key}": np.atleast_1d(np.asarray(value, dtype=float)) for key, value in values.items()}


def latency_scalars(input_to_command_s: float, input_to_valve_s: float) -> dict[str, np.ndarray]:
    """The two latencies [s] of the tick: input read -> command used, and input read -> valves."""
    return {"/telemetry/latency/input_to_command_s": np.array([input_to_command_s]),
            "/telemetry/latency/input_to_valve_s": np.array([input_to_valve_s])}

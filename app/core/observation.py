"""What the loop tells drivers and worlds each control tick (read-only snapshots; no simulator handles)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from app.core.command import Gripper


@dataclass(frozen=True)
class Observation:
    """The measured state after a control tick, as an operator (or the scripted operator) would see it.

    Attributes:
        time_s: loop time [s].
        q, qd: chain joint angles [rad] and speeds [rad/s], shape (n,).
        tool_position: tool origin in the world [m], shape (3,).
        tool_rotation: tool orientation in the world, shape (3, 3).
        gripper_opening_m: distance between the finger pads [m].
        limiter: name of the safety limiter that acted this tick ("" when none).
        severity: how hard it acted, in [0, 1] (0 none, 1 motion stopped): for haptic feedback.
        in_contact: the arm touches something other than a held object.
    """

    time_s: float
    q: np.ndarray
    qd: np.ndarray
    tool_position: np.ndarray
    tool_rotation: np.ndarray
    gripper_opening_m: float = 0.0
    limiter: str = ""
    severity: float = 0.0
    in_contact: bool = False


@dataclass(frozen=True)
class Waypoint:
    """One target of a scripted plan: a tool pose in the world plus a gripper action on arrival.

    Attributes:
        position: target tool position [m], shape (3,).
        rotation: target tool orientation (3, 3), or None to keep the orientation at the plan's start.
        gripper: gripper request issued once the pose is reached.
        dwell_s: time [s] to wait at the pose (with the gripper request held) before the next waypoint.
        tolerance_m: position tolerance [m] for "reached".
        tolerance_rad: orientation tolerance [rad] for "reached".
        speed_scale: speed scale in (0, 1] used while approaching this waypoint.
        label: a name for logs and events.
    """

    position: np.ndarray
    rotation: np.ndarray | None = None
    gripper: Gripper = Gripper.HOLD
    dwell_s: float = 0.0
    tolerance_m: float = 0.005
    tolerance_rad: float = 0.01
    speed_scale: float = 1.0
    label: str = field(default="")

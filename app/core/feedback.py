"""Feedback: what the loop tells the operator interface after each control tick (``Driver.send_feedback``).

One frozen value per tick, built by the loop (app/session/loop.py) from the status lights, the safety layer,
the joint state and the task: a driver turns it into whatever its device can show (a gamepad rumbles with the
limiter's severity and on contact; a phone shows the lights and vibrates; a master arm lights its LED and pushes
back). It carries no simulator handles, only numbers an operator station could receive over a link.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from app.core.command import Gripper
from app.core.errors import CommandError

RGB = tuple[int, int, int]


@dataclass(frozen=True)
class LightState:
    """One status light as the operator sees it (seed section 4.5.3.1, Tables 2 and 3).

    Attributes:
        state: the machine's state name ("off", "on", "actuated", "fault", "active", "error").
        colour: its colour name ("dark", "green", "orange", "red", "blue", "amber").
        rgb: its colour as 0..255 red, green, blue.
        reason: why it entered this state ("" when there is nothing to say).
    """

    state: str = "off"
    colour: str = "dark"
    rgb: RGB = (60, 60, 60)
    reason: str = ""

    def __post_init__(self) -> None:
        if len(self.rgb) != 3 or not all(isinstance(c, int) and 0 <= c <= 255 for c in self.rgb):
            raise CommandError(f"light rgb must be three integers in 0..255, got {self.rgb!r}")


@dataclass(frozen=True)
class Feedback:
    """The loop's per-tick feedback to the driver (see module docstring).

    Attributes:
        time_s: loop time [s] at the end of the tick it describes.
        interface, manipulator: the two status lights (Table 2 and Table 3).
        limiter: the safety limiter that acted this tick ("" none); severity: how hard, in [0, 1].
        limit_distance_rad: per joint, the distance [rad] (prismatic: [m]) to the nearer limit, shape (n,);
            negative past a limit, NaN where the joint state is not finite.
        in_contact: the arm touches something other than the object it holds.
        gripper: the gripper request the loop acted on; holding: an object is grasped.
        estop: the driver reports a latched e-stop; fault: either light shows a fault or an error.
        contact_wrench_world: what the environment exerts on the hand (the links after the last chain joint)
            and on the object it holds, as force [N] (3) then moment [N m] (3) about the tool origin, in world
            axes; () when not measured. contact_wrench_tool: the same in the tool frame's axes.
        tool_jacobian: the arm's geometric Jacobian at the tool origin in world axes, shape (6, n) as six rows
            (linear [m/s] then angular [rad/s] per joint speed), so ``J^T w`` maps the contact wrench to joint
            torques [N m]; () when not given.
        gripper_force_n: grip force [N]: per finger, the sum of its contact normal forces, averaged over fingers.
    """

    time_s: float
    interface: LightState = LightState()
    manipulator: LightState = LightState()
    limiter: str = ""
    severity: float = 0.0
    limit_distance_rad: tuple[float, ...] = ()
    in_contact: bool = False
    gripper: Gripper = Gripper.HOLD
    holding: bool = False
    estop: bool = False
    fault: bool = False
    contact_wrench_world: tuple[float, ...] = ()
    contact_wrench_tool: tuple[float, ...] = ()
    tool_jacobian: tuple[tuple[float, ...], ...] = ()
    gripper_force_n: float = 0.0

    def __post_init__(self) -> None:
        if not math.isfinite(self.time_s):
            raise CommandError(f"feedback time_s must be a finite number of seconds, got {self.time_s!r}")
        if not 0.0 <= self.severity <= 1.0:  # False for NaN too
            raise CommandError(f"feedback severity must lie in [0, 1], got {self.severity!r}")
        for name in ("contact_wrench_world", "contact_wrench_tool"):
            if len(getattr(self, name)) not in (0, 6):
                raise CommandError(f"feedback {name} must be () or 6 numbers (force [N], moment [N m])")
        if self.tool_jacobian and (len(self.tool_jacobian) != 6 or len({len(r) for r in self.tool_jacobian}) != 1):
            raise CommandError("feedback tool_jacobian must be () or 6 rows of one length n (linear, then angular)")
        if not self.gripper_force_n >= 0.0:  # False for NaN too
            raise CommandError(f"feedback gripper_force_n must be a force >= 0 [N], got {self.gripper_force_n!r}")

"""OperatorCommand: the one typed message every driver produces and the loop consumes.

A driver never moves the arm; it describes what the operator asked for in normalised units.
The loop turns the normalised twist into physical units with the configured maxima:
``v [m/s] = twist[:3] * max_linear_mps * speed_scale`` and
``w [rad/s] = twist[3:] * max_angular_radps * speed_scale``. Angular components are angular
velocities about the axes of the chosen frame (not roll/pitch/yaw rates).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from app.core.errors import CommandError


class Mode(StrEnum):
    """What the command asks for: a task-space twist, a joint jog, or absolute joint targets."""

    TWIST = "twist"
    JOINT_JOG = "joint_jog"
    JOINT_POSITION = "joint_position"


class Frame(StrEnum):
    """The frame a twist is expressed in: the base (world axes) or the tool."""

    BASE = "base"
    TOOL = "tool"


class Gripper(StrEnum):
    """Gripper request: open, close, or hold the current opening."""

    OPEN = "open"
    CLOSE = "close"
    HOLD = "hold"


_ENUMS = (("mode", Mode), ("frame", Frame), ("gripper", Gripper))


def _vector(name: str, value: object, length: int | None, bound: float | None) -> tuple[float, ...]:
    if type(value) is tuple and (length is None or len(value) == length) and all(  # fast path: plain floats
            type(v) is float and math.isfinite(v) and (bound is None or -bound <= v <= bound) for v in value):
        return value
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise CommandError(f"{name} must be a sequence of numbers, got {value!r}") from exc
    if arr.ndim != 1 or (length is not None and arr.shape[0] != length):
        want = f"({length},)" if length is not None else "a 1-D vector"
        raise CommandError(f"{name} must have shape {want}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise CommandError(f"{name} must be finite, got {arr.tolist()}")
    if bound is not None and np.any(np.abs(arr) > bound):
        raise CommandError(f"{name} components must lie in [-{bound}, {bound}], got {arr.tolist()}")
    return tuple(float(v) for v in arr)


@dataclass(frozen=True)
class OperatorCommand:
    """One operator request, validated at construction.

    Attributes:
        timestamp_s: time [s] on the loop's clock at which the input it carries was read.
        enable: the actuation / dead-man button; nothing moves without it.
        mode: :class:`Mode`.
        twist: 6 normalised components in [-1, 1]: linear x, y, z then angular x, y, z, in ``frame``.
        frame: :class:`Frame` of the twist.
        jog: normalised joint velocities in [-1, 1] (one per arm joint) for ``Mode.JOINT_JOG``.
        joint_targets: absolute joint angles [rad] (one per arm joint) for ``Mode.JOINT_POSITION``.
        gripper: :class:`Gripper` request.
        speed_scale: live speed scale in [0, 1] multiplying the configured maxima.
    """

    timestamp_s: float
    enable: bool = False
    mode: Mode = Mode.TWIST
    twist: tuple[float, ...] = (0.0,) * 6
    frame: Frame = Frame.BASE
    jog: tuple[float, ...] | None = None
    joint_targets: tuple[float, ...] | None = None
    gripper: Gripper = Gripper.HOLD
    speed_scale: float = 1.0
    source: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if not isinstance(self.timestamp_s, (int, float)) or not math.isfinite(self.timestamp_s):
            raise CommandError(f"timestamp_s must be a finite number of seconds, got {self.timestamp_s!r}")
        if not isinstance(self.enable, (bool, np.bool_)):
            raise CommandError(f"enable must be a bool, got {self.enable!r}")
        for attr, enum in _ENUMS:
            value = getattr(self, attr)
            if type(value) is enum:  # already a member (the common case): no conversion
                continue
            try:
                set_(self, attr, enum(value))
            except ValueError:
                valid = ", ".join(e.value for e in enum)
                raise CommandError(f"{attr} must be one of {valid}, got {getattr(self, attr)!r}") from None
        set_(self, "twist", _vector("twist", self.twist, 6, 1.0))
        if self.jog is not None:
            set_(self, "jog", _vector("jog", self.jog, None, 1.0))
        if self.joint_targets is not None:
            set_(self, "joint_targets", _vector("joint_targets", self.joint_targets, None, 4 * math.pi))
        if self.mode is Mode.JOINT_JOG and self.jog is None:
            raise CommandError("mode joint_jog needs jog (normalised joint velocities)")
        if self.mode is Mode.JOINT_POSITION and self.joint_targets is None:
            raise CommandError("mode joint_position needs joint_targets [rad]")
        scale = self.speed_scale
        if not isinstance(scale, (int, float)) or not math.isfinite(scale) or not 0.0 <= scale <= 1.0:
            raise CommandError(f"speed_scale must lie in [0, 1], got {scale!r}")

    def physical_twist(self, max_linear_mps: float, max_angular_radps: float) -> np.ndarray:
        """The twist in physical units, shape (6,): [m/s] x3 then [rad/s] x3, in ``self.frame``."""
        scale = np.array([max_linear_mps] * 3 + [max_angular_radps] * 3) * self.speed_scale
        return np.asarray(self.twist) * scale


def stop_command(timestamp_s: float) -> OperatorCommand:
    """The "no motion" command the loop substitutes for a missing or rejected one."""
    return OperatorCommand(timestamp_s=timestamp_s, enable=False)

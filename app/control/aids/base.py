"""The twist-aid contract: a stage between the operator's twist and the resolver (docs/operator-aids.md).

A :class:`TwistAid` reshapes the commanded world twist ``[vx, vy, vz, wx, wy, wz]`` [m/s, rad/s] of the tool
(its origin's velocity and its angular velocity) once per tick and says how hard it acted, like the safety
layer's limiters: ``apply(twist, ctx) -> (twist, severity)`` with severity in [0, 1] (0: untouched, 1: the
operator's motion is stopped or replaced). :class:`AidContext` is what the loop measured for the aids this tick;
it carries no simulator handles. :class:`AidChain` runs the switched-on aids in their fixed order and reports the
one that acted hardest (ties: the earlier), as ``SafetyResult`` does.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from app.core.errors import ConfigError


@dataclass(frozen=True, eq=False)
class NearPoint:
    """The arm's (or the held object's) nearest point to one world body, within the slow-down distance.

    Attributes:
        body: the world body's name; distance_m: the distance [m] (negative: penetration).
        normal: unit vector (3,) from the world body toward the arm.
        velocity_map: (3, 6): that point's velocity [m/s] per tool twist [m/s, rad/s] (rigid motion for the
            gripper and the held object, the point Jacobian times the tool Jacobian's pseudo-inverse for the
            other links).
    """

    body: str
    distance_m: float
    normal: np.ndarray
    velocity_map: np.ndarray


@dataclass(frozen=True, eq=False)
class AidContext:
    """What the aids may know of this tick (measured after the previous tick's physics).

    Attributes:
        dt_s: the control tick [s].
        tool_position: [m] (3,); tool_rotation: (3, 3), world axes.
        max_linear_mps, max_angular_radps: the speeds of a full-scale command [m/s], [rad/s] (for severities).
        guard_points: (k, 3) [m] points rigid with the tool that keep-out zones keep out (gripper corners, the held
            object's sphere centres); guard_radii: (k,) [m] the radius around each.
        near: the nearest points to the watched world bodies (proximity slow-down), nearest first.
        holding: an object is grasped.
    """

    dt_s: float
    tool_position: np.ndarray
    tool_rotation: np.ndarray
    max_linear_mps: float = 0.25
    max_angular_radps: float = 0.5
    guard_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    guard_radii: np.ndarray = field(default_factory=lambda: np.zeros(0))
    near: tuple[NearPoint, ...] = ()
    holding: bool = False

    def size(self, twist: np.ndarray) -> float:
        """A twist's size relative to a full-scale command (linear and angular parts normalised)."""
        return float(np.hypot(np.linalg.norm(twist[:3]) / self.max_linear_mps,
                              np.linalg.norm(twist[3:]) / self.max_angular_radps))

    def removed(self, before: np.ndarray, after: np.ndarray) -> float:
        """The share in [0, 1] of ``before``'s size that the aid took away (0 for a zero twist)."""
        size = self.size(before)
        return min(1.0, self.size(before - after) / size) if size > 0 else 0.0


class TwistAid(ABC):
    """One aid of the command path (module docstring). Attributes: name (registered, recorded), engaged (the
    aid holds the command now, e.g. the fixture inside its capture region; shown and logged on change)."""

    name: str = ""
    engaged: bool = False

    @abstractmethod
    def apply(self, twist: np.ndarray, ctx: AidContext) -> tuple[np.ndarray, float]:
        """The reshaped world twist (6,) [m/s, rad/s] and the severity in [0, 1]."""

    def reset(self) -> None:  # noqa: B027 - optional, stateless aids need nothing
        """Forget any state (a new session or a teleport)."""


@dataclass(frozen=True, eq=False)
class AidResult:
    """What the aids did this tick: the twist the resolver gets, the aid that acted hardest ("" none) and its
    severity, every switched-on aid's severity (name -> [0, 1]) and the aids that acted, in order."""

    twist: np.ndarray
    aid: str = ""
    severity: float = 0.0
    severities: dict[str, float] = field(default_factory=dict)
    acted: tuple[str, ...] = ()


class AidChain:
    """The session's aids in their fixed order, each switched on or off (``--aids``, console key toggles).

    Args:
        aids: every aid the session can use, in the order they run.
        enabled: the names switched on at the start.
    """

    def __init__(self, aids: Iterable[TwistAid], enabled: Iterable[str] = ()) -> None:
        self.aids = list(aids)
        self.names = tuple(a.name for a in self.aids)
        self.enabled: set[str] = set()
        for name in enabled:
            self.switch(name, True)

    def switch(self, name: str, on: bool) -> None:
        """Switch aid ``name`` on or off (ConfigError lists the aids this chain has)."""
        if name not in self.names:
            raise ConfigError(f"aid {name!r} is not available here; choose from: {', '.join(self.names)}")
        if on:
            self.enabled.add(name)
        else:
            self.enabled.discard(name)
            self.aids[self.names.index(name)].reset()

    def toggle(self, name: str) -> bool:
        """Flip aid ``name``; returns whether it is on now."""
        self.switch(name, name not in self.enabled)
        return name in self.enabled

    def apply(self, twist: np.ndarray, ctx: AidContext) -> AidResult:
        """Run the switched-on aids in order on ``twist`` (6,); a non-finite result from an aid stops the
        motion (zero twist, severity 1) rather than pass on."""
        out = np.asarray(twist, dtype=float)
        severities: dict[str, float] = {}
        for aid in self.aids:
            if aid.name not in self.enabled:
                continue
            shaped, severity = aid.apply(out, ctx)
            shaped = np.asarray(shaped, dtype=float)
            if shaped.shape != (6,) or not np.all(np.isfinite(shaped)) or not 0.0 <= severity <= 1.0:
                shaped, severity = np.zeros(6), 1.0
            out, severities[aid.name] = shaped, float(severity)
        acted = tuple(n for n, s in severities.items() if s > 0)
        if not acted:
            return AidResult(out, "", 0.0, severities, ())
        worst = max(acted, key=lambda n: severities[n])  # max keeps the first of equals
        return AidResult(out, worst, severities[worst], severities, acted)

    def reset(self) -> None:
        """Reset every aid's state."""
        for aid in self.aids:
            aid.reset()

"""Guidance fixture (``--aids fixture``): inside the world's capture region the tool moves only along the hole
axis, and its orientation is held to it.

With the tool point p inside :class:`~app.core.aids.GuideAxis`'s capture region, axis direction d:

- linear: only the operator's component along d passes, ``(v . d) d``, plus a pull back onto the axis,
  ``-k_lat * lateral(p)``;
- angular: only the roll about d passes, ``(w . d) d``, plus a turn of the tool axis a (the tool-frame principal
  axis nearest to d when the fixture engaged, in world axes) onto d, ``k_rot * angle(a, d) * unit(a x d)``.

The pulls never outrun the operator: the linear one is capped at the operator's linear speed, the angular one at
the operator's activity (the larger of the two normalised speeds) times the angular maximum, so without input
nothing moves. Severity: the share of the operator's twist removed (``AidContext.removed``).
"""

from __future__ import annotations

import numpy as np

from app.control.aids.base import AidContext, TwistAid
from app.core.aids import GuideAxis
from app.core.errors import ConfigError


class GuidanceFixture(TwistAid):
    """Projects the twist onto the guide axis inside its capture region (module docstring).

    Args:
        axis: the world's guide axis (None: the aid never engages).
        lateral_gain_per_s, rotation_gain_per_s: pull gains [1/s] onto the axis and its direction, > 0. The
            default 1/s suits the hydraulic arm's lag (at 4/s it oscillates about the axis under the PID).
    """

    name = "fixture"

    def __init__(self, axis: GuideAxis | None, lateral_gain_per_s: float = 1.0, rotation_gain_per_s: float = 1.0
                 ) -> None:
        if not (lateral_gain_per_s > 0 and rotation_gain_per_s > 0):
            raise ConfigError(f"fixture gains must be > 0 [1/s], got {lateral_gain_per_s}, {rotation_gain_per_s}")
        self.axis = axis
        self.lateral_gain, self.rotation_gain = lateral_gain_per_s, rotation_gain_per_s
        self.tool_axis: np.ndarray | None = None  # tool-frame unit axis held along the guide (set on engaging)

    def reset(self) -> None:
        self.engaged, self.tool_axis = False, None

    def apply(self, twist: np.ndarray, ctx: AidContext) -> tuple[np.ndarray, float]:
        axis = self.axis
        if axis is None or not axis.captures(ctx.tool_position):
            self.reset()
            return twist, 0.0
        d, rot = np.asarray(axis.direction), ctx.tool_rotation
        if self.tool_axis is None:  # the tool axis nearest to the guide, pointing along it
            local = rot.T @ d
            k = int(np.argmax(np.abs(local)))
            self.tool_axis = np.eye(3)[k] * np.sign(local[k])
        self.engaged = True
        v, w = twist[:3], twist[3:]
        kept = np.concatenate([(v @ d) * d, (w @ d) * d])  # the operator's motion along and about the axis
        speed = float(np.linalg.norm(v))
        activity = max(speed / ctx.max_linear_mps, float(np.linalg.norm(w)) / ctx.max_angular_radps)
        _, lateral = axis.offset(ctx.tool_position)
        pull = _limit(-self.lateral_gain * lateral, speed)
        a = rot @ self.tool_axis
        cross = np.cross(a, d)
        sin, cos = float(np.linalg.norm(cross)), float(a @ d)
        turn = np.zeros(3) if sin < 1e-12 else cross / sin * np.arctan2(sin, cos) * self.rotation_gain
        turn = _limit(turn, activity * ctx.max_angular_radps)
        return kept + np.concatenate([pull, turn]), ctx.removed(twist, kept)


def _limit(vector: np.ndarray, limit: float) -> np.ndarray:
    """``vector`` shortened to at most ``limit`` (>= 0) long."""
    norm = float(np.linalg.norm(vector))
    return vector if norm <= limit else vector * (limit / norm)

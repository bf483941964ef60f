"""Proximity slow-down (``--aids proximity``): MoveIt Servo's collision velocity scaling, sized per world.

For each near point (``AidContext.near``: the arm's or the held object's nearest point to a watched world body,
at distance d) the factor ``s(d)`` falls smoothly (a smoothstep) from 1 at the world's ``slow_down_m`` to 0 at its
``stop_m`` (:class:`~app.core.aids.ProximityDistances`). The twist is scaled by the smallest factor among the near
points it moves *toward* their body: a point's velocity is ``velocity_map @ twist`` and it approaches when its
component along the normal toward the arm is negative (beyond 0.1 % of its speed: sliding along passes). Motion
away from every near point is never slowed, so the operator can always back out. Scaling the whole twist keeps
its direction, as the safety layer's limiters do. Severity: 1 - the factor.
"""

from __future__ import annotations

import numpy as np

from app.control.aids.base import AidContext, TwistAid
from app.core.aids import ProximityDistances

SLIDE_TOLERANCE = 1e-3  # an approach slower than this share of the point's speed counts as sliding along


def smooth_factor(distance_m: float, distances: ProximityDistances) -> float:
    """The speed factor in [0, 1] at ``distance_m`` [m]: 0 at and below stop_m, 1 at and beyond slow_down_m."""
    x = (distance_m - distances.stop_m) / (distances.slow_down_m - distances.stop_m)
    x = min(1.0, max(0.0, x))
    return x * x * (3.0 - 2.0 * x)


class ProximitySlowdown(TwistAid):
    """Scales approaching motion down near the world (module docstring).

    Args:
        distances: the world's slow-down and stop distances [m].
    """

    name = "proximity"

    def __init__(self, distances: ProximityDistances) -> None:
        self.distances = distances
        self.nearest = ""  # the body that set the factor this tick ("" none)

    def reset(self) -> None:
        self.engaged, self.nearest = False, ""

    def factor(self, twist: np.ndarray, ctx: AidContext) -> tuple[float, str]:
        """The scale factor for ``twist`` (6,) and the body that sets it ("" when nothing slows it)."""
        scale, body = 1.0, ""
        for near in ctx.near:
            s = smooth_factor(near.distance_m, self.distances)
            if s >= scale:
                continue
            velocity = near.velocity_map @ twist  # (3,) [m/s] of the near point
            approach = -float(near.normal @ velocity)
            if approach > SLIDE_TOLERANCE * float(np.linalg.norm(velocity)) + 1e-12:
                scale, body = s, near.body
        return scale, body

    def apply(self, twist: np.ndarray, ctx: AidContext) -> tuple[np.ndarray, float]:
        scale, self.nearest = self.factor(twist, ctx)
        self.engaged = bool(ctx.near) and min(n.distance_m for n in ctx.near) < self.distances.slow_down_m
        if scale >= 1.0:
            return twist, 0.0
        return twist * scale, 1.0 - scale

"""Keep-out zones (``--aids keepout``): the tool and the held object never enter the world's zones.

Every guard point p_i (``AidContext.guard_points``: the gripper's box corners, the held object's sphere centres,
each with a radius) and every zone (:mod:`app.core.aids`: planes, boxes) give one constraint on the next tick:
with d the point's clearance (signed distance minus its radius minus ``margin_m``) and n the zone's outward
normal there, the point's approach speed may cover at most ``approach_fraction`` of the clearance per tick,

    n . (v + w x r_i) >= -approach_fraction * max(d, 0) / dt,     r_i = p_i - tool,

so a point closes on a zone geometrically and never crosses it (inside the margin it may not approach further,
and is not pushed out: nothing moves without the operator). The twist is corrected by changing only its linear
part (sweeps over the violated constraints, along each normal), which keeps the operator's rotation and lets
the tool slide along a zone; if the sweeps leave a constraint violated (a corner the corrections fight over) the
whole twist is scaled down until every constraint holds (zero always does). Severity: the share of the
operator's twist removed.
"""

from __future__ import annotations

import numpy as np

from app.control.aids.base import AidContext, TwistAid
from app.core.aids import KeepOutZone
from app.core.errors import ConfigError

SWEEPS = 8


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross products of (k, 3) arrays (np.cross costs ten times as much for small k)."""
    return np.column_stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1], a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
                            a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]])


class KeepOutZones(TwistAid):
    """Constrains the twist so no guard point enters a zone (module docstring).

    Args:
        zones: the world's keep-out zones.
        margin_m: clearance [m] kept from every zone, >= 0.
        approach_fraction: share of the clearance a point may close per tick, in (0, 1].
    """

    name = "keepout"

    def __init__(self, zones: tuple[KeepOutZone, ...], margin_m: float = 0.005, approach_fraction: float = 0.5
                 ) -> None:
        if not (margin_m >= 0 and 0 < approach_fraction <= 1):
            raise ConfigError(f"keep-out: need margin_m >= 0 [m] and 0 < approach_fraction <= 1, got {margin_m}, "
                              f"{approach_fraction}")
        self.zones, self.margin_m, self.fraction = tuple(zones), margin_m, approach_fraction
        self.inside: set[str] = set()  # zones some guard point is within the margin of (engaged)

    def reset(self) -> None:
        self.engaged, self.inside = False, set()

    def constraints(self, ctx: AidContext) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rows g (m, 6) and bounds b (m,) of ``g . twist >= b``, and each row's zone normal (m, 3)."""
        points = np.asarray(ctx.guard_points, dtype=float).reshape(-1, 3)
        if not len(points) or not self.zones:
            self.inside, self.engaged = set(), False
            return np.zeros((0, 6)), np.zeros(0), np.zeros((0, 3))
        r = points - ctx.tool_position  # (k, 3)
        rows, bounds, normals, inside = [], [], [], set()
        for zone in self.zones:
            dist, n = zone.distances(points)
            clearance = dist - ctx.guard_radii - self.margin_m  # (k,) [m]
            if np.any(clearance <= 0):
                inside.add(zone.name)
            rows.append(np.hstack([n, _cross(r, n)]))  # n . (w x r) = w . (r x n)
            bounds.append(-self.fraction * np.maximum(clearance, 0.0) / ctx.dt_s)
            normals.append(n)
        self.inside, self.engaged = inside, bool(inside)
        return np.vstack(rows), np.concatenate(bounds), np.vstack(normals)

    def apply(self, twist: np.ndarray, ctx: AidContext) -> tuple[np.ndarray, float]:
        g, b, normals = self.constraints(ctx)
        if not (np.all(np.isfinite(g)) and np.all(np.isfinite(b))):  # a broken measurement: no motion
            return np.zeros(6), 1.0
        if not b.size or np.all(g @ twist >= b):
            return twist, 0.0
        out = np.array(twist, dtype=float)
        for _ in range(SWEEPS):
            short = b - g @ out  # > 0 where violated
            if np.all(short <= 1e-12):
                break
            for i in np.flatnonzero(short > 1e-12):
                gap = b[i] - g[i] @ out
                if gap > 0:
                    out[:3] += gap * normals[i]  # g_i . [n_i, 0] = |n_i|^2 = 1
        rate = g @ out
        closing = rate < 0
        if np.any(rate < b - 1e-12):  # corrections fought: scale down, zero satisfies every constraint
            out *= max(0.0, min(1.0, float(np.min(b[closing] / rate[closing]))))
        return out, ctx.removed(twist, out)

"""Joint couplings (Appendix B.2, B.3): how an actuator's stroke or angle moves its joint.

- gear: actuator coordinate = ratio * joint coordinate (a motor through a gearbox, or a cylinder
  directly on a prismatic joint with ratio 1);
- cylinder linkage on a revolute joint: the cosine rule (x + d)^2 = a^2 + b^2 - 2 a b cos(theta_c),
  theta_c = angle_at_zero + direction * q; the lever arm l = dx/dtheta = a b sin(theta_c) / (x + d)
  (= a sin(beta) by the sine rule) turns cylinder force F into joint torque T = F l; the stroke is
  limited to [0, stroke] (end stops).

:class:`Transmission` stacks k couplings and returns the ratio j (k,) = d(actuator)/d(joint), so that
actuator speed = j * joint speed and joint torque = j * actuator force.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from app.actuation.hydraulics.params import DriveSpec, Linkage
from app.core.errors import ConfigError


def linkage_stroke(theta_c: np.ndarray | float, a: float, b: float, d: float) -> np.ndarray:
    """Cylinder stroke x [m] at triangle angle ``theta_c`` [rad] (cosine rule)."""
    return np.sqrt(a * a + b * b - 2.0 * a * b * np.cos(theta_c)) - d


def linkage_angle(x: np.ndarray | float, a: float, b: float, d: float) -> np.ndarray:
    """Triangle angle theta_c [rad] at stroke ``x`` [m] (inverse cosine rule)."""
    return np.arccos(np.clip((a * a + b * b - (np.asarray(x) + d) ** 2) / (2.0 * a * b), -1.0, 1.0))


def lever_arm(theta_c: np.ndarray | float, a: float, b: float, d: float) -> np.ndarray:
    """Lever arm l = dx/dtheta_c = a b sin(theta_c) / (x + d) [m] at triangle angle ``theta_c`` [rad]."""
    return a * b * np.sin(theta_c) / (linkage_stroke(theta_c, a, b, d) + d)


def joint_range(link: Linkage, stroke_m: float) -> tuple[float, float]:
    """Joint angles [rad] (low, high) at the two stroke end stops of ``link``."""
    ends = [(float(linkage_angle(x, link.a_m, link.b_m, link.d_m)) - link.angle_at_zero_rad) * link.direction
            for x in (0.0, stroke_m)]
    return min(ends), max(ends)


class Transmission:
    """k couplings; only the linkage entries depend on the joint angle.

    Args:
        specs: the drives, one per actuator, in actuator order.
        lower, upper: joint ranges [rad or m] (k,) the couplings must cover (their end stops lie outside).
    """

    def __init__(self, specs: Sequence[DriveSpec], lower: np.ndarray, upper: np.ndarray) -> None:
        self.ratio = np.array([s.gear_ratio for s in specs], dtype=float)
        self.linked = np.array([i for i, s in enumerate(specs) if s.linkage is not None], dtype=int)
        links = [specs[i].linkage for i in self.linked]
        self.a = np.array([lk.a_m for lk in links])
        self.b = np.array([lk.b_m for lk in links])
        self.d = np.array([lk.d_m for lk in links])
        self.theta0 = np.array([lk.angle_at_zero_rad for lk in links])
        self.direction = np.array([lk.direction for lk in links])
        for i, lk in zip(self.linked, links, strict=True):
            a, b, d = lk.a_m, lk.b_m, lk.d_m
            if not (abs(a - b) < d and d + specs[i].stroke_m <= a + b + 1e-12):
                raise ConfigError(f"[joints.{specs[i].name}] cylinder linkage: the triangle needs |a - b| < d and "
                                  f"d + stroke <= a + b (a={a}, b={b}, d={d}, stroke={specs[i].stroke_m} m); "
                                  "change d, stroke_m, a or b")
            lo, hi = joint_range(lk, specs[i].stroke_m)
            if lo > lower[i] + 1e-9 or hi < upper[i] - 1e-9:
                raise ConfigError(f"[joints.{specs[i].name}] the cylinder's end stops cover joint angles "
                                  f"[{lo:.3f}, {hi:.3f}] rad but the joint moves in [{lower[i]:.3f}, {upper[i]:.3f}]; "
                                  "change stroke_m or angle_at_zero_rad")

    def ratios(self, q: np.ndarray) -> np.ndarray:
        """d(actuator)/d(joint) (k,) at joint coordinates ``q`` (k,): [rad/rad], [m/m] or the lever arm [m]."""
        if self.linked.size == 0:
            return self.ratio
        j = self.ratio.copy()
        theta_c = self.theta0 + self.direction * q[self.linked]
        j[self.linked] = self.direction * self.a * self.b * np.sin(theta_c) / np.sqrt(
            self.a * self.a + self.b * self.b - 2.0 * self.a * self.b * np.cos(theta_c))
        return j

"""What a world declares for the operator aids (``app/control/aids``): keep-out zones, a guidance axis and the
proximity slow-down distances. Plain geometry in world coordinates [m]; worlds build these and nothing else of
the aids (they may import only ``app.core`` and ``app.robot``). See docs/operator-aids.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from app.core.errors import ConfigError

Vec3 = tuple[float, float, float]


def _vec(value: Vec3, what: str, unit: bool = False) -> Vec3:
    """``value`` as three finite floats (normalised when ``unit``); ConfigError naming ``what`` otherwise."""
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ConfigError(f"{what} must be three finite numbers [m], got {value!r}")
    if unit:
        norm = float(np.linalg.norm(arr))
        if norm < 1e-9:
            raise ConfigError(f"{what} must be a non-zero direction, got {value!r}")
        arr = arr / norm
    return (float(arr[0]), float(arr[1]), float(arr[2]))


@dataclass(frozen=True)
class KeepOutPlane:
    """A half-space the tool and the held object may not enter: everything behind the plane through ``point``
    [m] whose ``normal`` points to the allowed side (normalised at construction)."""

    name: str
    point: Vec3
    normal: Vec3

    def __post_init__(self) -> None:
        object.__setattr__(self, "point", _vec(self.point, f"keep-out plane {self.name!r} point"))
        object.__setattr__(self, "normal", _vec(self.normal, f"keep-out plane {self.name!r} normal", unit=True))

    def distances(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed distances [m] (k,) of ``points`` (k, 3) (positive on the allowed side) and the outward
        normals (k, 3)."""
        n = np.asarray(self.normal)
        return (points - np.asarray(self.point)) @ n, np.broadcast_to(n, points.shape)


@dataclass(frozen=True)
class KeepOutBox:
    """An axis-aligned box [m] (``centre`` and positive ``half_extents``) the tool and the held object may not
    enter."""

    name: str
    centre: Vec3
    half_extents: Vec3

    def __post_init__(self) -> None:
        object.__setattr__(self, "centre", _vec(self.centre, f"keep-out box {self.name!r} centre"))
        object.__setattr__(self, "half_extents", _vec(self.half_extents, f"keep-out box {self.name!r} half_extents"))
        if min(self.half_extents) <= 0:
            raise ConfigError(f"keep-out box {self.name!r}: half_extents must be > 0 [m], got {self.half_extents}")

    def distances(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed distances [m] (k,) of ``points`` (k, 3) to the box surface (negative inside) and the outward
        normals (k, 3) there (inside: of the nearest face)."""
        local = points - np.asarray(self.centre)
        sign = np.where(local >= 0, 1.0, -1.0)
        excess = np.abs(local) - np.asarray(self.half_extents)  # (k, 3) > 0 outside along that axis
        out = np.maximum(excess, 0.0) * sign
        outside = np.linalg.norm(out, axis=1)  # (k,)
        face = np.argmax(excess, axis=1)  # the nearest face of a point inside (least negative excess)
        inside_normal = np.eye(3)[face] * sign[np.arange(len(points)), face, None]
        is_out = outside > 0
        normals = np.where(is_out[:, None], out / np.where(is_out, outside, 1.0)[:, None], inside_normal)
        return np.where(is_out, outside, excess[np.arange(len(points)), face]), normals


KeepOutZone = KeepOutPlane | KeepOutBox
FLOOR_ZONE = KeepOutPlane("floor", (0.0, 0.0, 0.0), (0.0, 0.0, 1.0))  # every world's default keep-out zone


@dataclass(frozen=True)
class GuideAxis:
    """A guidance fixture's axis (a hole the held object goes into) and its capture region.

    Attributes:
        name: shown in events ("clevis holes").
        point: a point on the axis [m], e.g. the centre of the hole's mouth; direction: into the hole
            (normalised at construction).
        capture_radius_m: the fixture engages while the tool point is at most this far from the axis [m] ...
        start_m, end_m: ... and its coordinate along the axis, measured from ``point`` along ``direction`` [m],
            lies in [start_m, end_m] (start_m < end_m; negative: before the mouth).
    """

    name: str
    point: Vec3
    direction: Vec3
    capture_radius_m: float = 0.05
    start_m: float = -0.5
    end_m: float = 0.5

    def __post_init__(self) -> None:
        object.__setattr__(self, "point", _vec(self.point, f"guide axis {self.name!r} point"))
        object.__setattr__(self, "direction", _vec(self.direction, f"guide axis {self.name!r} direction", unit=True))
        if not (math.isfinite(self.capture_radius_m) and self.capture_radius_m > 0):
            raise ConfigError(f"guide axis {self.name!r}: capture_radius_m must be > 0 [m], got "
                              f"{self.capture_radius_m!r}")
        if not (math.isfinite(self.start_m) and math.isfinite(self.end_m) and self.start_m < self.end_m):
            raise ConfigError(f"guide axis {self.name!r}: need finite start_m < end_m [m], got {self.start_m!r}, "
                              f"{self.end_m!r}")

    def offset(self, p: np.ndarray) -> tuple[float, np.ndarray]:
        """Coordinate [m] of point ``p`` (3,) along the axis and its perpendicular offset from it (3,) [m]."""
        e = p - np.asarray(self.point)
        s = float(e @ np.asarray(self.direction))
        return s, e - s * np.asarray(self.direction)

    def captures(self, p: np.ndarray) -> bool:
        """True while point ``p`` (3,) [m] lies in the capture region."""
        s, lateral = self.offset(p)
        return self.start_m <= s <= self.end_m and float(np.linalg.norm(lateral)) <= self.capture_radius_m


@dataclass(frozen=True)
class ProximityDistances:
    """Where the proximity slow-down acts: approaching motion is scaled down smoothly from 1 at
    ``slow_down_m`` [m] to 0 at ``stop_m`` [m] (closest distance between the arm or the held object and the
    world). ``ignore`` names world bodies (``WorldBody.name`` or its group before "/") the slow-down does not
    watch, e.g. the parts a guidance fixture steers the held object into. Defaults suit a 3 m hydraulic arm at
    0.25 m/s: 0.40 m is 1.6 s of full-speed travel, and 0.05 m is kept clear."""

    slow_down_m: float = 0.40
    stop_m: float = 0.05
    ignore: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if not (math.isfinite(self.slow_down_m) and math.isfinite(self.stop_m) and 0 <= self.stop_m < self.slow_down_m):
            raise ConfigError(f"proximity distances: need 0 <= stop_m < slow_down_m [m], got {self.stop_m!r}, "
                              f"{self.slow_down_m!r}")


@dataclass(frozen=True)
class WorldAids:
    """Everything one world declares for the aids (``World.keep_out()``, ``guide()``, ``proximity()``)."""

    keep_out: tuple[KeepOutZone, ...] = ()
    guide: GuideAxis | None = None
    proximity: ProximityDistances = ProximityDistances()

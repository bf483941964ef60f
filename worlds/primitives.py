"""Primitive shapes for world bodies: one description drives PyBullet collision/visual shapes, the body's mass
properties (uniform density) and the Rerun primitives the recorder draws.

Every :class:`Shape` is expressed in its body's centre-of-mass frame (the frame PyBullet reports poses in), so
a body's pose from ``getBasePositionAndOrientation`` or ``getLinkState(...)[0:2]`` places its shapes directly.
Cylinders and capsules lie along their local z axis; a capsule's ``length`` is the distance between the centres
of its end spheres (Bullet's convention).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import pybullet
from pybullet_utils.bullet_client import BulletClient

from app.core.errors import ConfigError

IDENTITY_QUAT = (0.0, 0.0, 0.0, 1.0)
STEEL_KG_M3 = 7850.0  # [kg/m^3]
KINDS = {"box": pybullet.GEOM_BOX, "cylinder": pybullet.GEOM_CYLINDER, "capsule": pybullet.GEOM_CAPSULE}
MAX_SHAPES = 16  # PyBullet's limit of shapes in one compound (collision arrays drop the rest, visual ones crash)


@dataclass(frozen=True)
class Shape:
    """One primitive in its body's frame.

    Attributes:
        kind: "box", "cylinder" or "capsule".
        size: box half extents (3,) [m]; cylinder or capsule (radius, length) [m].
        position: centre in the body frame [m].
        quaternion: orientation in the body frame (x, y, z, w).
        rgba: colour, components in [0, 1].
    """

    kind: str
    size: tuple[float, ...]
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quaternion: tuple[float, float, float, float] = IDENTITY_QUAT
    rgba: tuple[float, float, float, float] = (0.6, 0.6, 0.6, 1.0)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ConfigError(f"shape kind {self.kind!r} is not one of: {', '.join(KINDS)}")
        if len(self.size) != (3 if self.kind == "box" else 2) or min(self.size) <= 0:
            raise ConfigError(f"{self.kind} size {self.size} must be positive (box: 3 half extents; "
                              "cylinder/capsule: radius, length) [m]")

    def volume(self) -> float:
        """Volume [m^3]."""
        if self.kind == "box":
            return 8.0 * float(np.prod(self.size))
        r, h = self.size
        return math.pi * r * r * h + (4.0 / 3.0 * math.pi * r ** 3 if self.kind == "capsule" else 0.0)

    def inertia(self, mass: float) -> np.ndarray:
        """Inertia tensor (3, 3) [kg m^2] about the shape's own centre, in the shape's axes."""
        if self.kind == "box":
            a, b, c = (2 * v for v in self.size)
            return mass / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
        r, h = self.size
        if self.kind == "cylinder":
            ixx = mass * (3 * r * r + h * h) / 12.0
            return np.diag([ixx, ixx, mass * r * r / 2.0])
        m_cyl = mass * math.pi * r * r * h / self.volume()
        m_sph = mass - m_cyl  # both hemispheres together
        izz = m_cyl * r * r / 2.0 + m_sph * 2.0 * r * r / 5.0
        ixx = m_cyl * (h * h / 12.0 + r * r / 4.0) + m_sph * (2.0 * r * r / 5.0 + h * h / 4.0 + 3.0 * h * r / 8.0)
        return np.diag([ixx, ixx, izz])

    def rotation(self) -> np.ndarray:
        """Orientation in the body frame as a rotation matrix (3, 3)."""
        x, y, z, w = self.quaternion
        return pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()


def quat_about(axis: Sequence[float], angle_rad: float) -> tuple[float, float, float, float]:
    """xyzw quaternion of a rotation by ``angle_rad`` [rad] about ``axis`` (3,)."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    s = math.sin(angle_rad / 2.0)
    return (float(a[0] * s), float(a[1] * s), float(a[2] * s), math.cos(angle_rad / 2.0))


def transformed(shapes: Sequence[Shape], position: Sequence[float], quaternion: Sequence[float]) -> list[Shape]:
    """``shapes`` moved by the rigid transform (position [m], xyzw quaternion) into another frame."""
    x, y, z, w = quaternion
    rot = pin.Quaternion(w, x, y, z).normalized()
    out = []
    for s in shapes:
        p = rot.toRotationMatrix() @ np.asarray(s.position) + np.asarray(position)
        q = (rot * pin.Quaternion(s.quaternion[3], *s.quaternion[:3])).coeffs()  # xyzw
        out.append(Shape(s.kind, s.size, tuple(float(v) for v in p), tuple(float(v) for v in q), s.rgba))
    return out


def mass_properties(shapes: Sequence[Shape], mass: float) -> tuple[np.ndarray, np.ndarray]:
    """Centre of mass [m] (3,) and inertia tensor (3, 3) [kg m^2] about it, for ``mass`` [kg] spread uniformly
    over the shapes' volumes (overlaps counted twice)."""
    volumes = np.array([s.volume() for s in shapes])  # (k,)
    masses = mass * volumes / volumes.sum()  # (k,)
    centres = np.array([s.position for s in shapes])  # (k, 3)
    com = masses @ centres / mass
    inertia = np.zeros((3, 3))
    for s, m, c in zip(shapes, masses, centres, strict=True):
        rot = s.rotation()
        d = c - com
        inertia += rot @ s.inertia(m) @ rot.T + m * (d @ d * np.eye(3) - np.outer(d, d))
    return com, inertia


def shape_arrays(client: BulletClient, shapes: Sequence[Shape], offset: Sequence[float] = (0.0, 0.0, 0.0),
                 visual: bool = True) -> tuple[int, int]:
    """Create one compound collision shape (and visual shape) from ``shapes`` shifted by ``offset`` [m];
    returns (collision index, visual index or -1)."""
    kinds = [KINDS[s.kind] for s in shapes]
    half = [list(s.size) if s.kind == "box" else [0.0, 0.0, 0.0] for s in shapes]
    radii = [s.size[0] if s.kind != "box" else 0.0 for s in shapes]
    lengths = [s.size[1] if s.kind != "box" else 0.0 for s in shapes]
    pos = [list(np.asarray(s.position) + np.asarray(offset)) for s in shapes]
    quats = [list(s.quaternion) for s in shapes]
    col = client.createCollisionShapeArray(shapeTypes=kinds, halfExtents=half, radii=radii, lengths=lengths,
                                           collisionFramePositions=pos, collisionFrameOrientations=quats)
    if len(shapes) > MAX_SHAPES:
        raise ConfigError(f"{len(shapes)} shapes in one body; PyBullet allows {MAX_SHAPES}: split the body")
    vis = -1
    if visual:
        vis = client.createVisualShapeArray(shapeTypes=kinds, halfExtents=half, radii=radii, lengths=lengths,
                                            rgbaColors=[list(s.rgba) for s in shapes], visualFramePositions=pos,
                                            visualFrameOrientations=quats)
    return col, vis


def create_body(client: BulletClient, shapes: Sequence[Shape], mass: float, position: Sequence[float],
                quaternion: Sequence[float] = IDENTITY_QUAT, friction: float = 0.5) -> int:
    """A single rigid body of ``mass`` [kg] (0: static) from at most ``MAX_SHAPES`` ``shapes`` given about its
    centre of mass.

    Free bodies use maximal coordinates (a plain Bullet rigid body: its contacts cost the solver far less than
    a one-link multibody's, which matters once the arm's multibody touches it).

    Raises ConfigError when a dynamic body's shapes are not centred on the origin (poses are reported at the
    centre of mass, and the shapes are described in that frame).
    """
    col, vis = shape_arrays(client, shapes)
    body = client.createMultiBody(baseMass=mass, baseCollisionShapeIndex=col, baseVisualShapeIndex=vis,
                                  basePosition=list(position), baseOrientation=list(quaternion),
                                  useMaximalCoordinates=mass > 0)
    if mass > 0:
        com, inertia = mass_properties(shapes, mass)
        if np.linalg.norm(com) > 1e-6:
            raise ConfigError(f"a dynamic body's shapes must be centred on its centre of mass; it is at {com} m")
        # the mass must be passed again: for a maximal-coordinates body PyBullet otherwise zeroes it
        client.changeDynamics(body, -1, mass=mass, localInertiaDiagonal=list(np.diag(inertia)))
    client.changeDynamics(body, -1, lateralFriction=friction)
    return body


def holed_plate(apothem_m: float, hole_apothem_m: float, thickness_m: float, sides: int = 16,
                rgba: tuple[float, float, float, float] = (0.45, 0.47, 0.5, 1.0)) -> list[Shape]:
    """A regular ``sides``-gon plate with a coaxial ``sides``-gon hole, normal along local z, centred at 0.

    Built from one box per side, each spanning radially from the hole's flat (``hole_apothem_m`` [m]) to the
    plate's flat (``apothem_m`` [m]); the boxes overlap near the hole, so the hole is exactly the regular polygon
    of that apothem (a round pin of radius r has ``hole_apothem_m - r`` clearance at every flat).
    """
    if not 0 < hole_apothem_m < apothem_m or sides < 6:
        raise ConfigError(f"holed plate needs 0 < hole ({hole_apothem_m}) < plate ({apothem_m}) apothem [m] "
                          f"and >= 6 sides (got {sides})")
    half_width = apothem_m * math.tan(math.pi / sides)
    radial = (apothem_m - hole_apothem_m) / 2.0
    centre = (apothem_m + hole_apothem_m) / 2.0
    out = []
    for k in range(sides):
        theta = 2.0 * math.pi * k / sides
        out.append(Shape("box", (radial, half_width, thickness_m / 2.0),
                         (centre * math.cos(theta), centre * math.sin(theta), 0.0), quat_about((0, 0, 1), theta),
                         rgba))
    return out

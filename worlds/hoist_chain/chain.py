"""Chain links, their layout and the contract of the two chain models (``--hoist-chain collision|simple``).

A link is a rounded rectangular ring of four capsules in its local y-z plane (long axis z). Consecutive links
are turned 90 degrees about the chain axis; hanging taut, their centres are one pitch apart
(pitch = outer length - 2 bar diameters). Links are indexed from the bottom (0, the one in the clevis).
The models (worlds/hoist_chain/models.py) differ in how links hang together; in both, the crane hook is on a
vertical prismatic axis (the hoist, driven by the world) and a vertical swivel with Coulomb friction
``swivel_friction_nm``.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
import pybullet
from pybullet_utils.bullet_client import BulletClient

from worlds.base import WorldBody
from worlds.hoist_chain.config import LinkGeometry
from worlds.primitives import IDENTITY_QUAT, Shape, mass_properties, quat_about

LINK_RGBA = (0.55, 0.36, 0.2, 1.0)
MARK_RGBA = (0.9, 0.1, 0.1, 1.0)
HOOK_RGBA = (0.9, 0.75, 0.1, 1.0)
HOOK_MASS_KG = 40.0  # [kg] hook block and shackle (moves with the hoist rope)
LINK_DAMPING = 0.5  # [1/s] Bullet's velocity damping of a free link (the rattle of real chain links; default 0.04)
JOINT_DAMPING_NMS = 50.0  # [N m s/rad] viscous damping of each link-to-link axis of the simple model


def link_shapes(geometry: LinkGeometry, marked: bool = False) -> list[Shape]:
    """A link's four capsules in its centre frame (plane y-z); ``marked`` paints one side bar red."""
    r, s, e = geometry.radius_m, geometry.side_offset_m, geometry.end_offset_m
    across = quat_about((1, 0, 0), math.pi / 2)  # capsule z axis -> y
    return [Shape("capsule", (r, 2 * e), (0.0, -s, 0.0), IDENTITY_QUAT, MARK_RGBA if marked else LINK_RGBA),
            Shape("capsule", (r, 2 * e), (0.0, s, 0.0), IDENTITY_QUAT, LINK_RGBA),
            Shape("capsule", (r, 2 * s), (0.0, 0.0, e), across, LINK_RGBA),
            Shape("capsule", (r, 2 * s), (0.0, 0.0, -e), across, LINK_RGBA)]


def shackle_shapes(geometry: LinkGeometry) -> list[Shape]:
    """The hook's shackle in the hook frame (origin at the pin's centre; pin along x, through the top link)."""
    r, gap = geometry.radius_m, 2.0 * geometry.bar_diameter_m
    cheek = (0.015, 0.05, 0.20)
    along_x = quat_about((0, 1, 0), math.pi / 2)
    return [Shape("capsule", (r, 2 * gap), (0.0, 0.0, 0.0), along_x, HOOK_RGBA),
            Shape("box", cheek, (gap + cheek[0], 0.0, cheek[2] - r), IDENTITY_QUAT, HOOK_RGBA),
            Shape("box", cheek, (-gap - cheek[0], 0.0, cheek[2] - r), IDENTITY_QUAT, HOOK_RGBA),
            Shape("box", (gap + 2 * cheek[0], 0.05, 0.04), (0.0, 0.0, 2 * cheek[2] - r + 0.04), IDENTITY_QUAT,
                  HOOK_RGBA)]


# centre [m] (3,), xyzw quaternion (4,), linear [m/s] (3,) and angular [rad/s] (3,) velocity, world axes
LinkState = tuple[tuple[float, float, float], tuple[float, float, float, float], tuple[float, float, float],
                  tuple[float, float, float]]


@dataclass(frozen=True)
class ChainLayout:
    """Where the chain hangs: the bottom link's centre [m] (3,), link count and each link's yaw [rad] (N,)."""

    bottom_centre: tuple[float, float, float]
    count: int
    yaws: tuple[float, ...]

    def centres(self, geometry: LinkGeometry) -> np.ndarray:
        """Centres of the links hanging taut, bottom first, shape (N, 3) [m]."""
        out = np.tile(np.asarray(self.bottom_centre, dtype=float), (self.count, 1))
        out[:, 2] += geometry.pitch_m * np.arange(self.count)
        return out

    def hook_pin(self, geometry: LinkGeometry) -> np.ndarray:
        """Centre of the shackle pin [m] (3,), resting on the top link's upper bar from inside."""
        top = self.centres(geometry)[-1]
        return top + np.array([0.0, 0.0, geometry.end_offset_m - geometry.bar_diameter_m])


class ChainModel(ABC):
    """A hanging chain: builds its bodies, resets them, reports link poses and its crane axes."""

    name = ""

    def __init__(self, geometry: LinkGeometry, link_mass_kg: float, swivel_friction_nm: float) -> None:
        self.geometry = geometry
        self.link_mass_kg = link_mass_kg
        self.swivel_friction_nm = swivel_friction_nm
        self.link_shapes = [tuple(link_shapes(geometry, marked=(i == 0))) for i in range(2)]
        self.hook_shapes = tuple(shackle_shapes(geometry))
        _, inertia = mass_properties(self.link_shapes[1], link_mass_kg)
        self.link_inertia = list(np.diag(inertia))  # (3,) [kg m^2], principal axes = link axes
        self.client: BulletClient | None = None

    @abstractmethod
    def build(self, client: BulletClient, layout: ChainLayout) -> None:
        """Create the bodies hanging taut at ``layout``."""

    @abstractmethod
    def reset(self, layout: ChainLayout) -> None:
        """Put every body back at ``layout``, at rest."""

    @abstractmethod
    def link_poses(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """(centre [m] (3,), xyzw quaternion (4,)) of every link, bottom first."""

    @abstractmethod
    def bodies(self) -> list[WorldBody]:
        """Hook and links as recorded bodies (links graspable)."""

    @property
    def hanging_mass_kg(self) -> float:
        """Everything the hoist rope carries: links, hook and any joint crosses [kg]."""
        c = self.client
        body, joint = self.hoist_axis
        return sum(c.getDynamicsInfo(b, j)[0] for b, j in self._rope_load(body, joint))

    def _rope_load(self, body: int, joint: int) -> list[tuple[int, int]]:
        """(body, link) pairs the rope carries: every link of the hook body from the slider down, and free links."""
        c = self.client
        out = [(body, j) for j in range(joint, c.getNumJoints(body))]
        return out + [(b, -1) for b in getattr(self, "links", [])]

    @property
    @abstractmethod
    def hoist_axis(self) -> tuple[int, int]:
        """(body, joint index) of the hook's vertical prismatic axis (the hoist rope)."""

    @abstractmethod
    def link_velocities(self) -> np.ndarray:
        """Linear [m/s] and angular [rad/s] velocity of every link, shape (N, 6)."""

    @abstractmethod
    def link_states(self) -> list[LinkState]:
        """Every link's pose and velocity now, bottom first, as plain floats (the task's per-tick read: one
        batched query where PyBullet has one)."""

    def _quiet_motors(self, body: int, friction: dict[int, float]) -> None:
        """Default velocity motors off, except Coulomb friction [N m or N] on the joints in ``friction``."""
        c = self.client
        for j in range(c.getNumJoints(body)):
            c.setJointMotorControl2(body, j, pybullet.VELOCITY_CONTROL, targetVelocity=0.0, force=friction.get(j, 0.0))

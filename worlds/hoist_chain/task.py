"""Success detection for the hoist chain: where the bottom link is, how far it has turned, whether the arm let go.

The link's yaw is the heading of its plane's horizontal direction (its local y axis); it is unwrapped tick by
tick, so ``rotation_deg`` counts whole turns (a link turned 180 degrees looks like the start, but is not).
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np
import pybullet

from worlds.base import TaskStatus
from worlds.hoist_chain.chain import ChainModel
from worlds.primitives import quat_matrices


class Tolerances(Protocol):
    """The success tolerances the task reads (``worlds.hoist_chain.ChainConfig`` has them): seat depth [m],
    slot clearance [m], rotation tolerance [deg] and settling time [s]."""

    min_depth_m: float
    slot_clearance_m: float
    rotation_tol_deg: float
    settle_s: float


TOUCH_M = 0.001  # [m] contact points at most this far apart count as touching


def _rotation(quat: np.ndarray) -> np.ndarray:
    return np.reshape(pybullet.getMatrixFromQuaternion(quat), (3, 3))


def _wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))


class ChainTask:
    """Tracks the bottom link against the clevis slot.

    Args:
        chain: the chain model (link poses).
        arm_id: the arm's body id (contacts with it mean "held or touched").
        plate_top_z: height of the clevis plates' top [m].
        axis_xy: the slot's centre line (x, y) [m]; the slot runs along world y.
        slot_m: slot width [m].
        config: tolerances (a ``ChainConfig``).
    """

    def __init__(self, chain: ChainModel, arm_id: int, plate_top_z: float, axis_xy: tuple[float, float],
                 slot_m: float, config: Tolerances) -> None:
        self.chain, self.arm_id, self.plate_top_z = chain, arm_id, plate_top_z
        self.axis_xy = np.asarray(axis_xy)
        self.slot_m = slot_m
        self.config = config
        self.chain_bodies = {b.body_id for b in chain.bodies() if b.graspable}
        self.reset()

    def reset(self) -> None:
        """Forget the accumulated rotation and contact history (after the world's reset)."""
        self._yaw_prev: float | None = None
        self._turned = 0.0  # [rad] accumulated
        self._last_touch_s = 0.0
        self._touched_ever = False

    @staticmethod
    def yaw_of(quat: np.ndarray) -> float:
        """Heading [rad] of a link's plane (its local y axis projected on the floor), 0 along world y."""
        x, y, z, w = quat
        return math.atan2(-2 * (x * y - z * w), 1 - 2 * (x * x + z * z))  # local y axis: column 1 of R

    def _touched(self) -> bool:
        points = pybullet.getContactPoints(bodyA=self.arm_id, physicsClientId=self.chain.client._client)
        return any(p[2] in self.chain_bodies and p[8] <= TOUCH_M for p in points)

    def measure(self, centre: np.ndarray, quat: np.ndarray) -> dict[str, float]:
        """Geometry of the bottom link at (centre [m] (3,), xyzw quaternion (4,)) against the slot."""
        g = self.chain.geometry
        rot = _rotation(quat)
        tilt = math.acos(min(1.0, abs(rot[2, 2])))
        lowest = centre[2] - g.end_offset_m * abs(rot[2, 2]) - g.side_offset_m * abs(rot[2, 1]) - g.radius_m
        plane = abs(_wrap(self.yaw_of(quat)))
        return {"seat_depth_m": float(self.plate_top_z - lowest),
                "lateral_offset_m": float(abs(centre[0] - self.axis_xy[0])),
                "along_offset_m": float(abs(centre[1] - self.axis_xy[1])),
                "plane_error_deg": math.degrees(min(plane, math.pi - plane)), "tilt_deg": math.degrees(tilt)}

    def seated(self, m: dict[str, float]) -> bool:
        """The link sits in the slot: deep enough, centred, its plane along the slot, upright."""
        c = self.config
        return bool(m["seat_depth_m"] >= c.min_depth_m and m["lateral_offset_m"] <= c.slot_clearance_m + 0.005
                and m["along_offset_m"] <= 0.05 and m["plane_error_deg"] <= c.rotation_tol_deg
                and m["tilt_deg"] <= c.rotation_tol_deg)

    def status(self, time_s: float) -> TaskStatus:
        """The task status now (call once per control tick: it accumulates the link's rotation)."""
        poses = self.chain.link_poses()
        centre, quat = poses[0]
        yaw = self.yaw_of(quat)
        if self._yaw_prev is not None:
            self._turned += _wrap(yaw - self._yaw_prev)
        self._yaw_prev = yaw
        if self._touched():
            self._last_touch_s, self._touched_ever = time_s, True
        m = self.measure(centre, quat)
        turned_deg = math.degrees(self._turned)
        centres = np.array([p for p, _ in poses])  # (N, 3)
        gaps = np.linalg.norm(np.diff(centres, axis=0), axis=1) - self.chain.geometry.pitch_m  # (N-1,)
        seated = self.seated(m)
        turned_ok = abs(abs(turned_deg) - 180.0) <= self.config.rotation_tol_deg
        settled = self._touched_ever and time_s - self._last_touch_s >= self.config.settle_s
        success = bool(seated and turned_ok and settled)
        if success:
            phase = "done"
        elif seated and turned_ok:
            phase = "reseated"
        elif m["seat_depth_m"] < 0.0:
            phase = "lifted"
        else:
            phase = "seated" if seated else "out"
        progress = 0.8 * min(1.0, abs(turned_deg) / 180.0) + 0.1 * (seated and turned_ok) + 0.1 * success
        details = {"rotation_deg": turned_deg, **m, "max_link_gap_m": float(gaps.max()),
                   "kinetic_energy_j": self.kinetic_energy(poses)}
        return TaskStatus(progress=float(progress), success=success, phase=phase,
                          details={k: float(v) for k, v in details.items()})

    def kinetic_energy(self, poses: list[tuple[np.ndarray, np.ndarray]]) -> float:
        """Kinetic energy of the chain's links [J] at their ``poses`` (diagonal link inertia in the link axes)."""
        v = self.chain.link_velocities()  # (N, 6)
        rot = quat_matrices(np.array([q for _, q in poses]))  # (N, 3, 3)
        w_body = np.einsum("nji,nj->ni", rot, v[:, 3:])  # (N, 3) angular velocity in link axes
        return float(0.5 * self.chain.link_mass_kg * np.sum(v[:, :3] ** 2)
                     + 0.5 * np.sum(np.asarray(self.chain.link_inertia) * w_body ** 2))

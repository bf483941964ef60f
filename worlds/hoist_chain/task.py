"""Success detection for the hoist chain: where the bottom link is, how far it has turned, whether the arm let go.

The link's yaw is the heading of its plane's horizontal direction (its local y axis); it is unwrapped tick by
tick, so ``rotation_deg`` counts whole turns (a link turned 180 degrees looks like the start, but is not).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import Protocol

import numpy as np
import pybullet

from worlds.base import TaskStatus
from worlds.hoist_chain.chain import ChainModel, LinkState


class Tolerances(Protocol):
    """The success tolerances the task reads (``worlds.hoist_chain.ChainConfig`` has them): seat depth [m],
    slot clearance [m], rotation tolerance [deg] and settling time [s]."""

    min_depth_m: float
    slot_clearance_m: float
    rotation_tol_deg: float
    settle_s: float


TOUCH_M = 0.001  # [m] contact points at most this far apart count as touching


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
        self._axis_x, self._axis_y = (float(v) for v in axis_xy)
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

    def _touched(self, points: Sequence[tuple] | None = None) -> bool:
        if points is None:
            points = pybullet.getContactPoints(bodyA=self.arm_id, physicsClientId=self.chain.client._client)
        return any(p[2] in self.chain_bodies and p[8] <= TOUCH_M for p in points)

    def measure(self, centre: Sequence[float], quat: Sequence[float]) -> dict[str, float]:
        """Geometry of the bottom link at (centre [m] (3,), xyzw quaternion (4,)) against the slot."""
        g = self.chain.geometry
        rot = pybullet.getMatrixFromQuaternion(quat)  # row-major (9,): rot[7], rot[8] are R[2, 1], R[2, 2]
        tilt = math.acos(min(1.0, abs(rot[8])))
        lowest = centre[2] - g.end_offset_m * abs(rot[8]) - g.side_offset_m * abs(rot[7]) - g.radius_m
        plane = abs(_wrap(self.yaw_of(quat)))
        return {"seat_depth_m": float(self.plate_top_z - lowest),
                "lateral_offset_m": float(abs(centre[0] - self._axis_x)),
                "along_offset_m": float(abs(centre[1] - self._axis_y)),
                "plane_error_deg": math.degrees(min(plane, math.pi - plane)), "tilt_deg": math.degrees(tilt)}

    def seated(self, m: dict[str, float]) -> bool:
        """The link sits in the slot: deep enough, centred, its plane along the slot, upright."""
        c = self.config
        return bool(m["seat_depth_m"] >= c.min_depth_m and m["lateral_offset_m"] <= c.slot_clearance_m + 0.005
                and m["along_offset_m"] <= 0.05 and m["plane_error_deg"] <= c.rotation_tol_deg
                and m["tilt_deg"] <= c.rotation_tol_deg)

    def status(self, time_s: float, contact_points: Sequence[tuple] | None = None) -> TaskStatus:
        """The task status now (call once per control tick: it accumulates the link's rotation).
        ``contact_points``: the arm's contact points this step (``Sim.arm_contact_points``); None: queried here."""
        states = self.chain.link_states()
        centre, quat = states[0][0], states[0][1]
        yaw = self.yaw_of(quat)
        if self._yaw_prev is not None:
            self._turned += _wrap(yaw - self._yaw_prev)
        self._yaw_prev = yaw
        if self._touched(contact_points):
            self._last_touch_s, self._touched_ever = time_s, True
        m = self.measure(centre, quat)
        turned_deg = math.degrees(self._turned)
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
        details = {"rotation_deg": turned_deg, **m, "max_link_gap_m": self.max_gap(states),
                   "kinetic_energy_j": self.kinetic_energy(states)}
        return TaskStatus(progress=float(progress), success=success, phase=phase,
                          details={k: float(v) for k, v in details.items()})

    def max_gap(self, states: Sequence[LinkState]) -> float:
        """The largest distance [m] between neighbouring link centres beyond the pitch (0 hanging taut)."""
        gaps = []  # plain floats: the same arithmetic as numpy's row norms, without its per-call cost
        for (a, _, _, _), (b, _, _, _) in itertools.pairwise(states):
            dx, dy, dz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
            gaps.append(math.sqrt(dx * dx + dy * dy + dz * dz))
        return max(gaps) - self.chain.geometry.pitch_m if gaps else 0.0

    def kinetic_energy(self, states: Sequence[LinkState]) -> float:
        """Kinetic energy of the chain's links [J] from their states (diagonal link inertia in the link axes)."""
        ix, iy, iz = self.chain.link_inertia
        linear = rotational = 0.0
        for _, quat, (vx, vy, vz), (wx, wy, wz) in states:  # plain floats: a handful of links per tick
            r = pybullet.getMatrixFromQuaternion(quat)  # row-major R; the link-axes rate is R^T w
            bx, by, bz = (r[0] * wx + r[3] * wy + r[6] * wz, r[1] * wx + r[4] * wy + r[7] * wz,
                          r[2] * wx + r[5] * wy + r[8] * wz)
            linear += vx * vx + vy * vy + vz * vz
            rotational += ix * bx * bx + iy * by * by + iz * bz * bz
        return 0.5 * self.chain.link_mass_kg * linear + 0.5 * rotational

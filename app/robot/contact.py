"""What the environment exerts on the arm's hand, from PyBullet's contact forces: the wrench at the tool and
the grip force, for force feedback (``Feedback.contact_wrench_*``, ``Feedback.gripper_force_n``).

The hand is the child link of the chain's last joint and every link below it (palm, fingers, tool frame).
Counted: the hand's contacts with other bodies except the held object, and the held object's contacts with
bodies other than the arm (with a fixed grasp constraint those reach the hand through the constraint, not as
contacts). Each point's force on the arm side is ``normal * n_on_B + f1 * d1 + f2 * d2`` (PyBullet's normal on
B points toward A), its moment taken about the tool origin. The grip force is, per finger link, the sum of the
normal forces of its contacts with anything (the held object included), averaged over the fingers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet

from app.robot.physics import Sim

TOUCH_M = 0.001  # [m] a contact point at most this far apart is a touch (Bullet reports pairs up to ~2 cm apart)


@dataclass(frozen=True)
class ContactReading:
    """One tick's contact forces: wrench (force [N] then moment [N m]) about the tool origin in world and in
    tool axes, shape (6,) each, and the grip force [N]."""

    wrench_world: np.ndarray
    wrench_tool: np.ndarray
    grip_force_n: float


class ContactSensor:
    """Reads :class:`ContactReading` values from a :class:`Sim` (see the module docstring)."""

    def __init__(self, sim: Sim) -> None:
        self.sim = sim
        c, arm = sim.client, sim.arm_id
        parent = {i: c.getJointInfo(arm, i)[16] for i in range(c.getNumJoints(arm))}
        root = sim.joint_ids[-1]  # a link's index is its parent joint's
        hand = {root}
        for link in sorted(parent):  # URDF order: parents come before their children
            if parent[link] in hand:
                hand.add(link)
        self.hand_links = frozenset(hand)
        self.finger_links = tuple(sim.finger_ids)

    def points(self, held: tuple[int, int] | None = None) -> tuple[tuple, tuple]:
        """The contact points a reading is made of, now: the arm's (body A) and the held object's (``held``: its
        (body id, link index); () when nothing is held). :meth:`read` turns them into forces at any later time."""
        if held is None:
            return self.sim.arm_contact_points(), ()
        held_points = pybullet.getContactPoints(bodyA=held[0], linkIndexA=held[1], physicsClientId=self.sim._cid)
        return self.sim.arm_contact_points(), tuple(held_points)

    def read(self, tool_position: np.ndarray, tool_rotation: np.ndarray, held: tuple[int, int] | None = None,
             points: tuple[tuple, tuple] | None = None) -> ContactReading:
        """The contact forces now, or of ``points`` (from :meth:`points`, taken with the same ``held``); ``held``
        is the held object's (body id, link index), None when nothing is held."""
        arm_id = self.sim.arm_id
        arm_points, held_points = self.points(held) if points is None else points
        hand = [p for p in arm_points if p[3] in self.hand_links and p[2] != arm_id
                and (held is None or p[2] != held[0]) and p[8] <= TOUCH_M]
        hand += [p for p in held_points if p[2] != arm_id and p[8] <= TOUCH_M]
        gripping = [p for p in arm_points if p[3] in self.finger_links and p[2] != arm_id and p[8] <= TOUCH_M]
        if not hand and not gripping:  # nothing touches the hand (most ticks): the same zeros, without the algebra
            return ContactReading(np.zeros(6), np.zeros(6), 0.0)
        fx = fy = fz = mx = my = mz = 0.0  # plain floats per point: numpy's element arithmetic, not its call cost
        ox, oy, oz = (float(v) for v in tool_position)
        for p in hand:
            (nx, ny, nz), (ax, ay, az), (bx, by, bz) = p[7], p[11], p[13]
            normal, first, second = p[9], p[10], p[12]
            f0 = normal * nx + first * ax + second * bx
            f1 = normal * ny + first * ay + second * by
            f2 = normal * nz + first * az + second * bz
            r0, r1, r2 = p[5][0] - ox, p[5][1] - oy, p[5][2] - oz
            fx, fy, fz = fx + f0, fy + f1, fz + f2
            mx, my, mz = mx + (r1 * f2 - r2 * f1), my + (r2 * f0 - r0 * f2), mz + (r0 * f1 - r1 * f0)
        force, moment = np.array([fx, fy, fz]), np.array([mx, my, mz])
        world = np.concatenate([force, moment])
        rot = np.asarray(tool_rotation, dtype=float)
        tool = np.concatenate([rot.T @ force, rot.T @ moment])
        per_finger = [sum(p[9] for p in gripping if p[3] == f) for f in self.finger_links]
        grip = float(np.mean(per_finger)) if per_finger else 0.0
        return ContactReading(world, tool, max(0.0, grip))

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

    def read(self, tool_position: np.ndarray, tool_rotation: np.ndarray,
             held: tuple[int, int] | None = None) -> ContactReading:
        """The contact forces now; ``held`` is the held object's (body id, link index), None when nothing is held."""
        sim = self.sim
        points = sim.arm_contact_points()
        hand = [p for p in points if p[3] in self.hand_links and p[2] != sim.arm_id
                and (held is None or p[2] != held[0]) and p[8] <= TOUCH_M]
        if held is not None:
            hand += [p for p in sim.client.getContactPoints(bodyA=held[0], linkIndexA=held[1])
                     if p[2] != sim.arm_id and p[8] <= TOUCH_M]
        force, moment = np.zeros(3), np.zeros(3)
        origin = np.asarray(tool_position, dtype=float)
        for p in hand:
            f = p[9] * np.asarray(p[7]) + p[10] * np.asarray(p[11]) + p[12] * np.asarray(p[13])
            force += f
            moment += np.cross(np.asarray(p[5]) - origin, f)
        world = np.concatenate([force, moment])
        rot = np.asarray(tool_rotation, dtype=float)
        tool = np.concatenate([rot.T @ force, rot.T @ moment])
        per_finger = [sum(p[9] for p in points if p[3] == f and p[2] != sim.arm_id and p[8] <= TOUCH_M)
                      for f in self.finger_links]
        grip = float(np.mean(per_finger)) if per_finger else 0.0
        return ContactReading(world, tool, max(0.0, grip))

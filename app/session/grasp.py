"""Grasping the way the seed's Gazebo gripper did (its appendix F.1.2, item 5).

Once per control tick the manager reads the arm's contacts. When both fingers have touched the same graspable
object for ``contact_ticks`` consecutive ticks while the gripper is closing, the object is grasped: in
``constraint`` mode a fixed constraint joins it to the palm at its current relative pose (``max_force_n``
bounds the constraint force); in ``friction`` mode nothing is added and contact friction alone holds it.
Opening releases it. While a payload body (a free base, see ``WorldBody.payload``) is welded to the palm, its mass and
inertia are added to the palm's body in the arm's pinocchio models (:class:`Payload`), so actuators that use
inverse dynamics compensate the payload, as an industrial controller told its payload does. A held object
that moves more than ``drop_distance_m`` from its grasp pose in the palm
(or, with friction, loses both fingers for ``contact_ticks``) is dropped. Grasp, release and drop are events.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import pybullet

from app.core.command import Gripper
from app.core.config import GRASP_MODES, GraspConfig
from app.robot.physics import Sim
from worlds.base import WorldBody

TOUCH_M = 0.001  # [m] a contact point at most this far apart is a touch (Bullet reports points up to 2 cm apart)

__all__ = ["GRASP_MODES", "TOUCH_M", "GraspConfig", "GraspEvent", "GraspManager", "Payload"]


@dataclass(frozen=True)
class GraspEvent:
    """What happened: kind ("grasp", "release", "drop"), the object's name and a message."""

    kind: str
    name: str
    text: str


def _frame_inverse(position: Sequence[float], quat: Sequence[float]) -> tuple[tuple, tuple]:
    return pybullet.invertTransform(position, quat)


def _se3(position: Sequence[float], quat: Sequence[float]) -> pin.SE3:
    x, y, z, w = quat
    return pin.SE3(pin.Quaternion(w, x, y, z).normalized().toRotationMatrix(), np.asarray(position, dtype=float))


class Payload:
    """Adds a welded object to the palm body of the arm's dynamic models (reduced and full), and takes it off."""

    def __init__(self, sim: Sim, palm_link: str = "palm") -> None:
        self.sim = sim
        robot = sim.robot
        self.entries = []  # (model, joint id, palm frame placement in the joint)
        for model in (robot.model, robot.full_model):
            if model.existFrame(palm_link):
                frame = model.frames[model.getFrameId(palm_link)]
                self.entries.append((model, frame.parentJoint, frame.placement))
        self.saved: list[pin.Inertia] | None = None

    def attach(self, palm_frame: tuple, obj_com: tuple, mass_kg: float, inertia_diag: Sequence[float]) -> None:
        """Add ``mass_kg`` [kg] with principal inertia ``inertia_diag`` [kg m^2] (3,) at world pose ``obj_com``
        (position, xyzw quaternion) to the palm whose URDF link frame is at world pose ``palm_frame``."""
        self.detach()
        f_m_o = _se3(*palm_frame).inverse() * _se3(*obj_com)  # object COM frame in the palm frame
        self.saved = []
        for model, joint, j_m_f in self.entries:
            j_m_o = j_m_f * f_m_o
            rot = j_m_o.rotation
            inertia = pin.Inertia(mass_kg, j_m_o.translation, rot @ np.diag(inertia_diag) @ rot.T)
            self.saved.append(model.inertias[joint].copy())
            model.inertias[joint] = model.inertias[joint] + inertia

    def detach(self) -> None:
        """Restore the palm bodies' own inertia (no effect when nothing is attached)."""
        if self.saved is None:
            return
        for (model, joint, _), original in zip(self.entries, self.saved, strict=True):
            model.inertias[joint] = original
        self.saved = None


class GraspManager:
    """Grasp state of the gripper over the world's graspable bodies (module docstring)."""

    def __init__(self, sim: Sim, objects: Sequence[WorldBody], config: GraspConfig | None = None) -> None:
        self.sim = sim
        self.config = config or GraspConfig()
        self.objects = {(o.body_id, o.link_index): o for o in objects if o.graspable}
        self.palm = sim.hand_link_id
        fingers = sorted(sim.finger_ids)
        # grasping needs a two-finger gripper; an arm without one is still teleoperated (gripper-free tasks)
        self.enabled = len(fingers) == 2
        self.reason = "" if self.enabled else (f"grasping off: {sim.robot.urdf_path.name} has {len(fingers)} "
                                               "finger joints below its tool link, a gripper needs 2")
        self.fingers = tuple(fingers)
        self.payload = Payload(sim)
        self.held: WorldBody | None = None
        self.grasp_pose: tuple[np.ndarray, np.ndarray] | None = None  # object COM in the palm COM frame
        self._constraint: int | None = None
        self._counts: dict[tuple[int, int], int] = {}
        self._lost = 0

    def _pose(self, body: int, link: int) -> tuple[tuple, tuple]:
        c = self.sim.client
        if link < 0:
            return c.getBasePositionAndOrientation(body)
        state = c.getLinkState(body, link, computeForwardKinematics=1)
        return state[0], state[1]

    def relative_pose(self, obj: WorldBody) -> tuple[np.ndarray, np.ndarray]:
        """``obj``'s centre-of-mass frame in the palm's: position [m] (3,), xyzw quaternion (4,)."""
        palm_p, palm_q = self._pose(self.sim.arm_id, self.palm)
        inv_p, inv_q = _frame_inverse(palm_p, palm_q)
        p, q = pybullet.multiplyTransforms(inv_p, inv_q, *self._pose(obj.body_id, obj.link_index))
        return np.array(p), np.array(q)

    def update(self, gripper: Gripper, points: Sequence[tuple]) -> list[GraspEvent]:
        """One control tick: ``gripper`` request and the arm's contact points (``getContactPoints(bodyA=arm)``)."""
        if not self.enabled:
            return []
        left, right = (set() for _ in range(2))
        for p in points:
            key = (p[2], p[4])
            if key in self.objects and p[3] in self.fingers and p[8] <= TOUCH_M:
                (left if p[3] == self.fingers[0] else right).add(key)
        both = left & right
        if self.held is None:
            return self._try_grasp(gripper, both)
        if gripper is Gripper.OPEN:
            return [self._let_go("release", "released")]
        return self._check_drop(left | right)

    def _try_grasp(self, gripper: Gripper, both: set[tuple[int, int]]) -> list[GraspEvent]:
        if gripper is not Gripper.CLOSE:
            self._counts.clear()
            return []
        self._counts = {key: self._counts.get(key, 0) + 1 for key in sorted(both)}
        ready = [key for key, n in self._counts.items() if n >= self.config.contact_ticks]
        if not ready:
            return []
        obj = self.objects[ready[0]]
        self.held, self._lost = obj, 0
        self.grasp_pose = self.relative_pose(obj)
        if GRASP_MODES[self.config.mode]:
            p, q = self.grasp_pose
            self._constraint = self.sim.client.createConstraint(
                self.sim.arm_id, self.palm, obj.body_id, obj.link_index, pybullet.JOINT_FIXED, [0, 0, 0],
                parentFramePosition=list(p), childFramePosition=[0, 0, 0], parentFrameOrientation=list(q),
                childFrameOrientation=[0, 0, 0, 1])
            self.sim.client.changeConstraint(self._constraint, maxForce=self.config.max_force_n)
            if obj.payload and obj.link_index < 0:  # a free body: its whole weight now hangs on the palm
                c = self.sim.client
                info = c.getDynamicsInfo(obj.body_id, -1)
                palm = c.getLinkState(self.sim.arm_id, self.palm, computeForwardKinematics=1)
                self.payload.attach((palm[4], palm[5]), c.getBasePositionAndOrientation(obj.body_id), info[0],
                                    info[2])
        self._counts.clear()
        return [GraspEvent("grasp", obj.name, f"{obj.name} grasped ({self.config.mode}) after "
                                              f"{self.config.contact_ticks} ticks of two-finger contact")]

    def _check_drop(self, touching: set[tuple[int, int]]) -> list[GraspEvent]:
        obj = self.held
        p, _ = self.relative_pose(obj)
        slip = float(np.linalg.norm(p - self.grasp_pose[0]))
        if slip > self.config.drop_distance_m:
            return [self._let_go("drop", f"dropped: slipped {slip * 1000:.0f} mm in the palm")]
        self._lost = 0 if (obj.body_id, obj.link_index) in touching or self._constraint is not None else self._lost + 1
        if self._lost >= self.config.contact_ticks:
            return [self._let_go("drop", "dropped: no finger contact")]
        return []

    def _let_go(self, kind: str, what: str) -> GraspEvent:
        obj = self.held
        if self._constraint is not None:
            self.sim.client.removeConstraint(self._constraint)
            self._constraint = None
        self.payload.detach()
        self.held, self.grasp_pose = None, None
        return GraspEvent(kind, obj.name, f"{obj.name} {what}")

    def reset(self) -> None:
        """Let go of anything held without an event (world reset)."""
        if self.held is not None:
            self._let_go("release", "reset")
        self._counts.clear()

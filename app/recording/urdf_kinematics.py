"""URDF joint kinematics for the recording, vectorised in numpy: the arm's joint transforms as Rerun columns
(one call per flush instead of one per joint) and every link's origin for framing the 3D view."""

from __future__ import annotations

import numpy as np
import rerun as rr
from rerun.urdf import UrdfTree


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of xyzw quaternions, broadcasting over leading axes (..., 4)."""
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack([aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz], axis=-1)


def rpy_quat(rpy: tuple[float, float, float]) -> np.ndarray:
    """URDF roll-pitch-yaw [rad] (fixed axes x, y, z) as an xyzw quaternion."""
    r, p, y = (np.array([np.sin(v / 2), np.cos(v / 2)]) for v in rpy)
    qx, qy, qz = np.array([r[0], 0, 0, r[1]]), np.array([0, p[0], 0, p[1]]), np.array([0, 0, y[0], y[1]])
    return quat_mul(qz, quat_mul(qy, qx))


def rotate(quat: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """Rotate vectors (..., 3) by xyzw quaternions (..., 4)."""
    u, w = quat[..., :3], quat[..., 3:]
    t = 2 * np.cross(u, vec)
    return vec + w * t + np.cross(u, t)


class JointKinematics:
    """Joint transforms (parent link -> child link) for many joint values at once, as Rerun columns.

    Equivalent to ``UrdfJoint.compute_transform`` for revolute, prismatic and fixed joints (a fixed joint's
    value is ignored), vectorised in numpy.
    """

    def __init__(self, tree: UrdfTree, names: list[str]) -> None:
        joints = [tree.get_joint_by_name(name) for name in names]
        self.count = len(joints)
        self.origin = np.array([j.origin_xyz for j in joints]).reshape(-1, 3)  # (J, 3) [m]
        self.origin_quat = np.array([rpy_quat(j.origin_rpy) for j in joints]).reshape(-1, 4)  # (J, 4) xyzw
        self.axis = np.array([j.axis for j in joints], dtype=float).reshape(-1, 3)  # (J, 3)
        self.prismatic = np.array([j.joint_type == "prismatic" for j in joints], dtype=bool)  # (J,)
        self.moving = np.array([j.joint_type in ("revolute", "continuous", "prismatic") for j in joints],
                               dtype=bool)  # (J,)
        self.parents = [j.parent_link for j in joints]
        self.children = [j.child_link for j in joints]
        # precomputed for transforms(): the origin rotation as a left-multiplying 4x4 matrix (q_origin * q), and
        # a prismatic joint's axis in the parent frame
        x, y, z, w = self.origin_quat.T
        self._left = np.stack([np.stack([w, -z, y, x], -1), np.stack([z, w, -x, y], -1),
                               np.stack([-y, x, w, z], -1), np.stack([-x, -y, -z, w], -1)], axis=1)  # (J, 4, 4)
        self._slide_axis = rotate(self.origin_quat, self.axis)  # (J, 3)

    def transforms(self, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Child-in-parent translations (T, J, 3) [m] and xyzw quaternions (T, J, 4) for values (T, J)."""
        values = np.where(self.moving, values, 0.0)
        half = np.where(self.prismatic, 0.0, values)[..., None] / 2  # (T, J, 1) [rad]
        q_axis = np.concatenate([self.axis * np.sin(half), np.cos(half)], axis=-1)  # (T, J, 4)
        quat = np.einsum("jab,tjb->tja", self._left, q_axis)  # q_origin * q_axis
        slide = np.where(self.prismatic, values, 0.0)[..., None]  # (T, J, 1) [m]
        return self.origin + slide * self._slide_axis, quat

    def columns(self, values: np.ndarray) -> rr.ComponentColumnList:
        """Transform3D columns for joint values (T, J) [rad or m]: T * J rows, tick-major."""
        translation, quat = self.transforms(values)
        ticks = values.shape[0]
        return rr.Transform3D.columns(translation=translation.reshape(-1, 3), quaternion=quat.reshape(-1, 4),
                                      parent_frame=self.parents * ticks, child_frame=self.children * ticks)


def link_origins(tree: UrdfTree, values: dict[str, float]) -> dict[str, np.ndarray]:
    """Every link's origin [m] (3,) in the root link's frame, for joint values by name (others at 0)."""
    joints = tree.joints()
    kin = JointKinematics(tree, [j.name for j in joints])
    translation, quat = kin.transforms(np.array([[values.get(j.name, 0.0) for j in joints]]))
    poses = {tree.root_link().name: (np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]))}
    pending = list(range(len(joints)))
    while pending:  # parents before children (a URDF is a tree rooted at its root link)
        ready = [i for i in pending if kin.parents[i] in poses]
        if not ready:
            break  # links not connected to the root are left out
        for i in ready:
            p, q = poses[kin.parents[i]]
            poses[kin.children[i]] = (p + rotate(q, translation[0, i]), quat_mul(q, quat[0, i]))
        pending = [i for i in pending if i not in ready]
    return {name: p for name, (p, _) in poses.items()}

"""The arm's visual geometry as boxes, cylinders and spheres, placed at any joint vector (pinocchio).

Used where the arm must be drawn or guarded away from the simulator's own state: the predictive display's ghost
arm (at a predicted joint vector) and the keep-out zones' guard points (the corners of the gripper's boxes).
A mesh is replaced by its bounding box; a URDF whose meshes cannot be loaded has no geometry (nothing is drawn
and only the tool point is guarded).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from app.robot.robot_model import RobotModel

CORNERS = np.array(list(itertools.product((-1.0, 1.0), repeat=3)))  # (8, 3) unit box corners


@dataclass(frozen=True)
class LinkShape:
    """One visual primitive of the arm.

    Attributes:
        link: the URDF link carrying it; kind: "box", "cylinder" or "sphere".
        size: box half extents (3,) [m]; cylinder (radius, length) [m]; sphere (radius,) [m].
        offset: the primitive's centre in its parent joint's frame (a pinocchio SE3); hand: rigid with the tool
            (on the last chain joint or the gripper's fingers).
        rgba: its URDF colour.
    """

    link: str
    kind: str
    size: tuple[float, ...]
    offset: pin.SE3
    hand: bool
    rgba: tuple[float, float, float, float]


def _primitive(geometry: object) -> tuple[str, tuple[float, ...], np.ndarray]:
    """(kind, size, centre offset (3,)) of a coal geometry; a mesh as its local bounding box."""
    name = type(geometry).__name__
    if name == "Box":
        return "box", tuple(float(v) for v in geometry.halfSide), np.zeros(3)
    if name == "Cylinder":
        return "cylinder", (float(geometry.radius), 2.0 * float(geometry.halfLength)), np.zeros(3)
    if name == "Sphere":
        return "sphere", (float(geometry.radius),), np.zeros(3)
    if name == "Capsule":  # drawn as its enclosing cylinder
        return "cylinder", (float(geometry.radius), 2.0 * (geometry.halfLength + geometry.radius)), np.zeros(3)
    geometry.computeLocalAABB()
    low, high = np.asarray(geometry.aabb_local.min_), np.asarray(geometry.aabb_local.max_)
    return "box", tuple(float(v) for v in np.maximum((high - low) / 2, 1e-3)), (high + low) / 2


def half_extents(shape: LinkShape) -> tuple[float, float, float]:
    """Half extents [m] of the box enclosing ``shape`` in its own axes (a cylinder lies along z)."""
    if shape.kind == "box":
        return shape.size[0], shape.size[1], shape.size[2]
    r = shape.size[0]
    return (r, r, shape.size[1] / 2) if shape.kind == "cylinder" else (r, r, r)


class ArmGeometry:
    """The arm's visual primitives (:class:`LinkShape`) and their world placements at a joint vector.

    Args:
        robot: the kinematic model; its URDF's visual geometry is read (meshes relative to the URDF's folder).
    """

    def __init__(self, robot: RobotModel) -> None:
        self.robot = robot
        full = self.model = robot.full_model
        self.data = full.createData()
        self.chain = np.array([full.joints[full.getJointId(name)].idx_q for name in robot.joint_names])
        try:
            geom = pin.buildGeomFromUrdf(full, str(robot.urdf_path), pin.GeometryType.VISUAL,
                                         package_dirs=[str(robot.urdf_path.parent)])
        except (ValueError, RuntimeError):  # a mesh that cannot be found or read: no geometry
            geom = pin.GeometryModel()
        last = full.getJointId(robot.joint_names[-1])
        hand = {last} | {j for j in range(1, full.njoints) if full.parents[j] == last}
        self.shapes: list[LinkShape] = []
        self._joints: list[int] = []
        for obj in geom.geometryObjects:
            kind, size, centre = _primitive(obj.geometry)
            offset = obj.placement * pin.SE3(np.eye(3), centre)
            rgba = tuple(float(c) for c in obj.meshColor)
            self.shapes.append(LinkShape(full.frames[obj.parentFrame].name, kind, size, offset,
                                         obj.parentJoint in hand, rgba))  # type: ignore[arg-type]
            self._joints.append(obj.parentJoint)

    def placements(self, q: np.ndarray, finger_travel_m: float = 0.0) -> list[pin.SE3]:
        """World placement of every shape's centre at chain joint vector ``q`` (n,) [rad], fingers at
        ``finger_travel_m`` [m]."""
        full_q = np.full(self.model.nq, finger_travel_m)
        full_q[self.chain] = q
        pin.forwardKinematics(self.model, self.data, full_q)
        return [self.data.oMi[j] * shape.offset for j, shape in zip(self._joints, self.shapes, strict=True)]

    def hand_corners(self, q: np.ndarray, finger_travel_m: float = 0.0) -> np.ndarray:
        """Corners (k, 3) [m] of the boxes rigid with the tool (a cylinder's or sphere's enclosing box)."""
        out = []
        for shape, placement in zip(self.shapes, self.placements(q, finger_travel_m), strict=True):
            if not shape.hand:
                continue
            size = half_extents(shape)
            out.append(placement.translation + (CORNERS * np.asarray(size)) @ placement.rotation.T)
        return np.vstack(out) if out else np.zeros((0, 3))

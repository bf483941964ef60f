"""The two hoist chain models behind :class:`~worlds.hoist_chain.chain.ChainModel`.

- ``collision``: every link is a free rigid body, interlocked with its neighbours by contact only (no joints;
  the seed's realistic model). The top link hangs on a shackle pin of the crane hook.
- ``simple``: one multibody; each link hangs from the one above on two revolute axes through their contact
  point (local x then y: a universal joint), and the top link turns on the hook about the vertical axis (the
  seed's Illustration 22). The hook's swivel joint is that vertical axis.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet
from pybullet_utils.bullet_client import BulletClient

from worlds.base import WorldBody
from worlds.hoist_chain.chain import HOOK_MASS_KG, JOINT_DAMPING_NMS, LINK_DAMPING, ChainLayout, ChainModel, LinkState
from worlds.primitives import IDENTITY_QUAT, Shape, mass_properties, quat_about, shape_arrays


def _yaw_quat(yaw: float) -> tuple[float, float, float, float]:
    return quat_about((0, 0, 1), yaw)


class CollisionChain(ChainModel):
    """Free interlocked rigid links (contact only) on a shackle hook (module docstring)."""

    name = "collision"

    def build(self, client: BulletClient, layout: ChainLayout) -> None:
        self.client = client
        pin_centre = layout.hook_pin(self.geometry)
        top_yaw = layout.yaws[-1]
        hook_col, hook_vis = shape_arrays(client, self.hook_shapes)
        self.anchor = pin_centre + np.array([0.0, 0.0, 0.6])
        hook_com, _ = mass_properties(self.hook_shapes, HOOK_MASS_KG)
        # base: the crane (fixed); link 0: hoist slider (prismatic z); link 1: shackle on the swivel (revolute z)
        self.hook = client.createMultiBody(
            baseMass=0.0, basePosition=list(self.anchor), baseOrientation=list(_yaw_quat(top_yaw)),
            linkMasses=[1.0, HOOK_MASS_KG], linkCollisionShapeIndices=[-1, hook_col],
            linkVisualShapeIndices=[-1, hook_vis], linkPositions=[[0, 0, 0], [0, 0, -0.6]],
            linkOrientations=[IDENTITY_QUAT, IDENTITY_QUAT], linkInertialFramePositions=[[0, 0, 0], list(hook_com)],
            linkInertialFrameOrientations=[IDENTITY_QUAT, IDENTITY_QUAT], linkParentIndices=[0, 1],
            linkJointTypes=[pybullet.JOINT_PRISMATIC, pybullet.JOINT_REVOLUTE], linkJointAxis=[[0, 0, 1], [0, 0, 1]])
        self._quiet_motors(self.hook, {1: self.swivel_friction_nm})
        self.hook_shapes_com = tuple(_shift(self.hook_shapes, -hook_com))
        self.links = []
        for i, (centre, yaw) in enumerate(zip(layout.centres(self.geometry), layout.yaws, strict=True)):
            col, vis = shape_arrays(client, self.link_shapes[min(i, 1)])
            body = client.createMultiBody(baseMass=self.link_mass_kg, baseCollisionShapeIndex=col,
                                          baseVisualShapeIndex=vis, basePosition=list(centre),
                                          baseOrientation=list(_yaw_quat(yaw)), useMaximalCoordinates=True)
            client.changeDynamics(body, -1, mass=self.link_mass_kg, localInertiaDiagonal=self.link_inertia,
                                  lateralFriction=0.4, linearDamping=LINK_DAMPING, angularDamping=LINK_DAMPING)
            self.links.append(body)
        self.reset(layout)

    def reset(self, layout: ChainLayout) -> None:
        c = self.client
        for j in range(2):
            c.resetJointState(self.hook, j, 0.0, 0.0)
        for body, centre, yaw in zip(self.links, layout.centres(self.geometry), layout.yaws, strict=True):
            c.resetBasePositionAndOrientation(body, list(centre), list(_yaw_quat(yaw)))
            c.resetBaseVelocity(body, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])

    def link_poses(self) -> list[tuple[np.ndarray, np.ndarray]]:
        get = self.client.getBasePositionAndOrientation
        return [(np.array(p), np.array(q)) for p, q in (get(b) for b in self.links)]

    def link_velocities(self) -> np.ndarray:
        return np.array([np.concatenate(self.client.getBaseVelocity(b)) for b in self.links])

    def link_states(self) -> list[LinkState]:
        cid, pose, velocity = self.client._client, pybullet.getBasePositionAndOrientation, pybullet.getBaseVelocity
        out = []
        for b in self.links:  # free bodies: no batched query; straight to pybullet (the wrapper costs ~0.4 us)
            p, q = pose(b, physicsClientId=cid)
            v, w = velocity(b, physicsClientId=cid)
            out.append((p, q, v, w))
        return out

    def bodies(self) -> list[WorldBody]:
        out = [WorldBody("chain/hook", self.hook, 1, self.hook_shapes_com)]
        out += [WorldBody(f"chain/link_{i}", b, -1, self.link_shapes[min(i, 1)], graspable=True,
                          payload=False) for i, b in enumerate(self.links)]
        return out

    @property
    def hoist_axis(self) -> tuple[int, int]:
        return self.hook, 0


class SimpleChain(ChainModel):
    """One multibody: hook slider, swivel, and two revolute axes between links (module docstring).

    Link frames: the top link's at its centre (on the swivel axis); every other link's at its pivot, half a
    pitch above its centre, with its inertial frame at the centre (so PyBullet reports link centres).
    """

    name = "simple"

    def build(self, client: BulletClient, layout: ChainLayout) -> None:
        self.client = client
        half = self.geometry.pitch_m / 2.0
        pin_centre = layout.hook_pin(self.geometry)
        self.anchor = pin_centre + np.array([0.0, 0.0, 0.6])
        top = layout.count - 1
        _, hook_vis = shape_arrays(client, self.hook_shapes)
        # rows: mass, collision, visual, position in parent frame, orientation, parent (0 = base), joint, axis, com
        rows: list[tuple] = [(HOOK_MASS_KG, -1, hook_vis, [0, 0, -0.6], IDENTITY_QUAT, 0, pybullet.JOINT_PRISMATIC,
                              [0, 0, 1], [0, 0, 0])]
        col, vis = shape_arrays(client, self.link_shapes[1 if top else 0])
        rows.append((self.link_mass_kg, col, vis, [0, 0, layout.centres(self.geometry)[top][2] - pin_centre[2]],
                     IDENTITY_QUAT, 1, pybullet.JOINT_REVOLUTE, [0, 0, 1], [0, 0, 0]))  # the swivel
        self.link_index = [0] * layout.count
        self.link_index[top] = 1
        for i in range(top - 1, -1, -1):
            parent = self.link_index[i + 1] + 1
            below = -half if i + 1 == top else -2.0 * half  # parent's lower pivot in the parent's frame
            yaw_rel = layout.yaws[i] - layout.yaws[i + 1]
            rows.append((0.1, -1, -1, [0, 0, below], IDENTITY_QUAT, parent, pybullet.JOINT_REVOLUTE, [1, 0, 0],
                         [0, 0, 0]))  # universal joint, first axis (massless cross)
            col, vis = shape_arrays(client, self.link_shapes[min(i, 1)], offset=(0.0, 0.0, -half))
            axis = _rotz(yaw_rel).T @ np.array([0.0, 1.0, 0.0])  # the parent's y axis, in this link's frame
            rows.append((self.link_mass_kg, col, vis, [0, 0, 0], _yaw_quat(yaw_rel), len(rows), pybullet.JOINT_REVOLUTE,
                         list(axis), [0, 0, -half]))
            self.link_index[i] = len(rows) - 1
        cols = list(zip(*rows, strict=True))
        self.body = client.createMultiBody(
            baseMass=0.0, basePosition=list(self.anchor), baseOrientation=list(_yaw_quat(layout.yaws[top])),
            linkMasses=list(cols[0]), linkCollisionShapeIndices=list(cols[1]), linkVisualShapeIndices=list(cols[2]),
            linkPositions=list(cols[3]), linkOrientations=list(cols[4]), linkParentIndices=list(cols[5]),
            linkJointTypes=list(cols[6]), linkJointAxis=list(cols[7]), linkInertialFramePositions=list(cols[8]),
            linkInertialFrameOrientations=[IDENTITY_QUAT] * len(rows))
        for link in self.link_index:
            client.changeDynamics(self.body, link, localInertiaDiagonal=self.link_inertia, lateralFriction=0.4)
        for joint in range(2, len(rows)):  # viscous (cheap) rather than a friction motor per axis
            client.changeDynamics(self.body, joint, jointDamping=JOINT_DAMPING_NMS)
        self._quiet_motors(self.body, {1: self.swivel_friction_nm})
        self._built_yaw = layout.yaws[top]
        self.reset(layout)

    def reset(self, layout: ChainLayout) -> None:
        """Every joint back to the taut layout the body was built at, at rest, turned on the swivel to the
        layout's top-link yaw (the links' relative yaws are fixed by the build)."""
        c = self.client
        for j in range(c.getNumJoints(self.body)):
            c.resetJointState(self.body, j, layout.yaws[-1] - self._built_yaw if j == 1 else 0.0, 0.0)

    def link_poses(self) -> list[tuple[np.ndarray, np.ndarray]]:
        states = self.client.getLinkStates(self.body, self.link_index, computeForwardKinematics=1)
        return [(np.array(s[0]), np.array(s[1])) for s in states]

    def link_velocities(self) -> np.ndarray:
        states = self.client.getLinkStates(self.body, self.link_index, computeLinkVelocity=1,
                                           computeForwardKinematics=1)
        return np.array([np.concatenate([s[6], s[7]]) for s in states])

    def link_states(self) -> list[LinkState]:
        states = pybullet.getLinkStates(self.body, self.link_index, computeLinkVelocity=1, computeForwardKinematics=1,
                                        physicsClientId=self.client._client)  # one query for every link
        return [(s[0], s[1], s[6], s[7]) for s in states]

    def bodies(self) -> list[WorldBody]:
        out = [WorldBody("chain/hook", self.body, 0, self.hook_shapes)]
        out += [WorldBody(f"chain/link_{i}", self.body, link, self.link_shapes[min(i, 1)], graspable=True,
                          payload=False) for i, link in enumerate(self.link_index)]
        return out

    @property
    def hoist_axis(self) -> tuple[int, int]:
        return self.body, 0


def _rotz(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _shift(shapes: tuple[Shape, ...], offset: np.ndarray) -> list[Shape]:
    return [Shape(s.kind, s.size, tuple(float(v) for v in np.asarray(s.position) + offset), s.quaternion, s.rgba)
            for s in shapes]


CHAIN_MODELS: dict[str, type[ChainModel]] = {"collision": CollisionChain, "simple": SimpleChain}

"""The PyBullet world: one client, the arm, a fixed step. Only the loop steps it.

Joint vectors here are over the arm's chain (the RobotModel's order), shape (n,), [rad] and [rad/s];
the gripper is reported as a finger travel [m] per finger (both fingers move together).
"""

from __future__ import annotations

import functools
import operator
import os
from dataclasses import dataclass
from typing import Any

import numpy as np
import pybullet
import pybullet_data
from pybullet_utils.bullet_client import BulletClient

from app.core.errors import ModelError
from app.robot.robot_model import RobotModel

_POSITION, _SPEED = operator.itemgetter(0), operator.itemgetter(1)  # of a getJointStates row


@dataclass(frozen=True, eq=False)
class ClosestPoint:
    """The nearest points of two bodies within a query distance (``Sim.closest_points``).

    Attributes:
        body_a, link_a: the queried body (the arm, or an object it holds) and its link (-1: the base).
        body_b, link_b: the other body and its link.
        distance_m: their distance [m] (negative: penetration).
        position_a: the point on A in the world [m] (3,); normal: unit vector (3,) from B toward A.
    """

    body_a: int
    link_a: int
    body_b: int
    link_b: int
    distance_m: float
    position_a: np.ndarray
    normal: np.ndarray


@dataclass(frozen=True)
class JointState:
    """Measured chain state: angles [rad] (n,), speeds [rad/s] (n,), and the mean finger travel [m] from the
    closed stop (0 for an arm without fingers)."""

    q: np.ndarray
    qd: np.ndarray
    finger_travel_m: float = 0.0


class CachedClient(BulletClient):
    """A BulletClient whose functions are bound to its client once. The stock wrapper builds a new
    ``functools.partial`` on every attribute access (~3 us; worlds, sensing and grasping make dozens a tick).

    Args:
        connection_mode: ``pybullet.DIRECT`` or ``pybullet.GUI``.
    """

    def __init__(self, connection_mode: int) -> None:  # (the stock one passes options="", which prints "argv[0]=")
        self._shapes: dict = {}
        self._pid = os.getpid()
        self._client = pybullet.connect(connection_mode)

    def __getattr__(self, name: str) -> Any:
        attribute = super().__getattr__(name)
        if isinstance(attribute, functools.partial):
            self.__dict__[name] = attribute  # later look-ups find it without __getattr__
        return attribute

    def disconnect(self) -> None:
        """Disconnect and forget the bound functions: a later call raises, as with the stock wrapper, instead of
        reaching a client PyBullet may have given the same id since."""
        client, self._client = self._client, -1
        for name in [k for k, v in self.__dict__.items() if isinstance(v, functools.partial)]:
            del self.__dict__[name]
        pybullet.disconnect(physicsClientId=client)


class Sim:
    """A PyBullet client holding the arm (fixed base) with the default joint motors disabled.

    Args:
        robot: the kinematic model whose chain names the controlled joints.
        physics_dt_s: fixed physics step [s].
        gui: open PyBullet's GUI instead of DIRECT.
        num_substeps: Bullet sub-steps per physics step (for stiff contact worlds).
    """

    def __init__(self, robot: RobotModel, physics_dt_s: float = 1e-3, gui: bool = False,
                 num_substeps: int = 0) -> None:
        self.robot = robot
        self.dt_s = physics_dt_s
        self.client = CachedClient(connection_mode=pybullet.GUI if gui else pybullet.DIRECT)
        c = self.client
        c.setAdditionalSearchPath(pybullet_data.getDataPath())
        c.setGravity(0, 0, -9.81)
        c.setPhysicsEngineParameter(fixedTimeStep=physics_dt_s, numSubSteps=num_substeps,
                                    deterministicOverlappingPairs=1)
        self.floor_id = c.loadURDF("plane.urdf")
        try:
            self.arm_id = c.loadURDF(str(robot.urdf_path), useFixedBase=True,
                                     flags=pybullet.URDF_USE_INERTIA_FROM_FILE)
        except pybullet.error as exc:
            c.disconnect()
            raise ModelError(f"--urdf {robot.urdf_path}: PyBullet cannot load it ({exc}); check its meshes and "
                             "XML") from None
        index = {c.getJointInfo(self.arm_id, i)[1].decode(): i for i in range(c.getNumJoints(self.arm_id))}
        link_index = {c.getJointInfo(self.arm_id, i)[12].decode(): i for i in range(c.getNumJoints(self.arm_id))}
        missing = [name for name in robot.joint_names if name not in index]
        if missing:
            raise ModelError(f"PyBullet did not load joints {missing} from {robot.urdf_path}")
        self.joint_ids = [index[name] for name in robot.joint_names]
        self.tool_link_id = link_index.get(robot.tool_link, -1)
        self.finger_names = self._find_fingers(index, set(robot.joint_names))
        self.finger_ids = [index[name] for name in self.finger_names]
        full = robot.full_model  # every movable joint, in pinocchio's order (for inverse dynamics)
        self.full_names = [full.names[j] for j in range(1, full.njoints)]
        if full.nq != len(self.full_names) or any(name not in index for name in self.full_names):
            raise ModelError(f"{robot.urdf_path.name}: every movable joint must be a 1-DOF joint PyBullet loads")
        self.full_ids = [index[name] for name in self.full_names]
        self.chain_in_full = np.array([self.full_names.index(name) for name in robot.joint_names])
        self.fingers_in_full = np.array([self.full_names.index(n) for n in self.finger_names], dtype=int)
        self.link_index = link_index
        self._chain_and_fingers = self.joint_ids + self.finger_ids  # the sensing read, chain first
        for i in range(c.getNumJoints(self.arm_id)):
            c.changeDynamics(self.arm_id, i, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0)
            c.setJointMotorControl2(self.arm_id, i, pybullet.VELOCITY_CONTROL, force=0.0)
        self._cid = c._client  # hot-path calls go straight to pybullet (BulletClient's wrapper costs ~3 us)
        self._contacts: tuple | None = None  # arm contact points of the current step (see arm_contact_points)
        self._moving: frozenset[int] | None = None  # see moving_links
        self.time_s = 0.0

    def _find_fingers(self, index: dict[str, int], chain: set[str]) -> list[str]:
        """Gripper fingers by structure, whatever their names: the prismatic joints off the chain below the hand,
        the last moving link the tool link is rigidly fixed to. An arm without such joints has no gripper."""
        c = self.client
        info = {i: c.getJointInfo(self.arm_id, i) for i in index.values()}
        parents = {i: row[16] for i, row in info.items()}  # PyBullet: link i hangs from joint i
        tool = self.tool_link_id
        while tool != -1 and info[tool][2] == pybullet.JOINT_FIXED:
            tool = parents[tool]
        self.hand_link_id = tool  # the link the fingers and the tool hang from (PyBullet link index; -1: base)

        def below_tool(link: int) -> bool:
            while link != -1:
                if link == tool:
                    return True
                link = parents[link]
            return False

        return [name for name, i in sorted(index.items(), key=lambda kv: kv[1])
                if name not in chain and info[i][2] == pybullet.JOINT_PRISMATIC and tool != -1
                and below_tool(parents[i])]

    def reset_arm(self, q: np.ndarray, finger_travel_m: float = 0.0) -> None:
        """Teleport the arm to ``q`` [rad] at rest and the fingers to ``finger_travel_m`` [m]."""
        for jid, value in zip(self.joint_ids, q, strict=True):
            self.client.resetJointState(self.arm_id, jid, float(value), 0.0)
        for jid in self.finger_ids:
            self.client.resetJointState(self.arm_id, jid, finger_travel_m, 0.0)
        self._contacts = None

    def joint_state(self) -> JointState:
        """Measured chain state from the simulator (the ground truth; controllers see encoders)."""
        states = pybullet.getJointStates(self.arm_id, self._chain_and_fingers, physicsClientId=self._cid)  # one call
        n = len(self.joint_ids)
        chain = states[:n]
        fingers = 0.0
        if len(states) > n:  # the fingers' mean travel, summed in numpy's order (np.mean gives the same bits)
            total = states[n][0]
            for row in states[n + 1:]:
                total += row[0]
            fingers = total / (len(states) - n)
        return JointState(np.fromiter(map(_POSITION, chain), float, n), np.fromiter(map(_SPEED, chain), float, n),
                          fingers)

    def full_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Positions and speeds of every movable joint in pinocchio's full-model order, shapes (nq,)."""
        states = pybullet.getJointStates(self.arm_id, self.full_ids, physicsClientId=self._cid)  # one call
        n = len(states)  # fromiter over the rows: cheaper than zip(*) and np.array (every physics step)
        return np.fromiter(map(_POSITION, states), float, n), np.fromiter(map(_SPEED, states), float, n)

    def set_full_torques(self, tau: np.ndarray) -> None:
        """Apply efforts [N m or N] to every movable joint, pinocchio's full-model order (nq,)."""
        pybullet.setJointMotorControlArray(self.arm_id, self.full_ids, pybullet.TORQUE_CONTROL,
                                           forces=tau.tolist(), physicsClientId=self._cid)

    def arm_touches(self, ignore: set[int] | frozenset[int] = frozenset()) -> bool:
        """Whether the arm touches a body other than itself and those in ``ignore`` now (the loop's contact flag).

        Only points within 1 mm count (Bullet reports pairs up to its contact margin, ~2 cm, apart)."""
        arm = self.arm_id
        return any(p[2] != arm and p[2] not in ignore and p[8] <= 1e-3 for p in self.arm_contact_points())

    def arm_contact_points(self) -> tuple:
        """PyBullet's raw contact points with the arm as body A, queried once per physics step (shared by the
        loop's contact flag, grasping and the task metrics)."""
        if self._contacts is None:
            self._contacts = pybullet.getContactPoints(bodyA=self.arm_id, physicsClientId=self._cid)
        return self._contacts

    def moving_links(self) -> frozenset[int]:
        """The arm's link indices that a chain joint moves (links fixed to the base, and the base, excluded)."""
        if self._moving is None:
            c, chain = self.client, set(self.joint_ids)
            parents = {i: c.getJointInfo(self.arm_id, i)[16] for i in range(c.getNumJoints(self.arm_id))}

            def moved(link: int) -> bool:
                while link != -1:
                    if link in chain:
                        return True
                    link = parents[link]
                return False

            self._moving = frozenset(i for i in parents if moved(i))
        return self._moving

    def closest_points(self, body_a: int, others: list[int], max_distance_m: float) -> list[ClosestPoint]:
        """Per other body, the nearest point pair between ``body_a`` and it within ``max_distance_m`` [m]
        (PyBullet's closest-point query; for the arm, only the links a chain joint moves), nearest first."""
        links = self.moving_links() if body_a == self.arm_id else None
        out = []
        for other in others:
            best = None
            for p in pybullet.getClosestPoints(body_a, other, max_distance_m, physicsClientId=self._cid):
                if links is not None and p[3] not in links:
                    continue
                if best is None or p[8] < best[8]:
                    best = p
            if best is not None:
                out.append(ClosestPoint(body_a, best[3], best[2], best[4], float(best[8]), np.array(best[5]),
                                        np.array(best[7])))
        return sorted(out, key=lambda cp: cp.distance_m)

    def body_pose(self, body: int, link: int = -1) -> tuple[np.ndarray, np.ndarray]:
        """A body's (or link's centre-of-mass frame's) position [m] (3,) and rotation (3, 3) now."""
        if link < 0:
            position, quat = pybullet.getBasePositionAndOrientation(body, physicsClientId=self._cid)
        else:
            position, quat = pybullet.getLinkState(body, link, computeForwardKinematics=1,
                                                   physicsClientId=self._cid)[:2]
        return np.array(position), np.array(pybullet.getMatrixFromQuaternion(quat)).reshape(3, 3)

    def step(self) -> None:
        """Advance the world by one physics step."""
        pybullet.stepSimulation(physicsClientId=self._cid)
        self._contacts = None
        self.time_s += self.dt_s

    def close(self) -> None:
        """Disconnect the client (safe to call twice)."""
        if self.client is not None:
            self.client.disconnect()
            self.client = None  # type: ignore[assignment]

"""Pinocchio FK and Jacobians agree with PyBullet and with central finite differences."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pybullet
import pytest

from app.core.errors import ModelError
from app.robot.robot_model import RobotModel
from tests.conftest import ARMS, HMM_URDF

N_CONFIGS = 100


@pytest.fixture(scope="module", params=sorted(ARMS))
def arm(request: pytest.FixtureRequest) -> tuple[RobotModel, int, int, list[int], int]:
    urdf, tool = ARMS[request.param]
    model = RobotModel(urdf, tool)
    client = pybullet.connect(pybullet.DIRECT)
    body = pybullet.loadURDF(str(urdf), useFixedBase=True, physicsClientId=client)
    names = {pybullet.getJointInfo(body, i, physicsClientId=client)[1].decode(): i
             for i in range(pybullet.getNumJoints(body, physicsClientId=client))}
    links = {pybullet.getJointInfo(body, i, physicsClientId=client)[12].decode(): i
             for i in range(pybullet.getNumJoints(body, physicsClientId=client))}
    yield model, client, body, [names[n] for n in model.joint_names], links[tool]
    pybullet.disconnect(client)


def _bullet_pose_and_jacobian(client: int, body: int, ids: list[int], link: int, q: np.ndarray):
    for jid, value in zip(ids, q, strict=True):
        pybullet.resetJointState(body, jid, value, physicsClientId=client)
    state = pybullet.getLinkState(body, link, computeForwardKinematics=True, physicsClientId=client)
    pos, quat = np.array(state[4]), np.array(state[5])
    movable = [i for i in range(pybullet.getNumJoints(body, physicsClientId=client))
               if pybullet.getJointInfo(body, i, physicsClientId=client)[2] != pybullet.JOINT_FIXED]
    all_q = [pybullet.getJointState(body, i, physicsClientId=client)[0] for i in movable]
    zeros = [0.0] * len(movable)  # the Jacobian point [0, 0, 0] is the URDF link origin (measured here)
    lin, ang = pybullet.calculateJacobian(body, link, [0.0, 0.0, 0.0], all_q, zeros, zeros, physicsClientId=client)
    cols = [movable.index(i) for i in ids]
    jac = np.vstack([np.array(lin)[:, cols], np.array(ang)[:, cols]])
    return pos, pin.Quaternion(quat[3], *quat[:3]).toRotationMatrix(), jac


def test_fk_and_jacobian_match_pybullet(arm, rng: np.random.Generator) -> None:
    model, client, body, ids, link = arm
    for _ in range(N_CONFIGS):
        q = model.random_q(rng)
        pose = model.fk(q)
        pos, rot, jac = _bullet_pose_and_jacobian(client, body, ids, link, q)
        np.testing.assert_allclose(pose.position, pos, atol=1e-6)  # PyBullet reports float32-accurate poses
        np.testing.assert_allclose(pose.rotation, rot, atol=1e-6)
        np.testing.assert_allclose(model.jacobian(q, "world"), jac, atol=1e-6)


def test_jacobians_match_central_differences(arm, rng: np.random.Generator) -> None:
    model = arm[0]
    h = 1e-6
    for _ in range(N_CONFIGS):
        q = model.random_q(rng, margin=1e-3)
        world = np.zeros((6, model.n))
        tool = np.zeros((6, model.n))
        rot = model.fk(q).rotation
        for i in range(model.n):
            dq = np.zeros(model.n)
            dq[i] = h
            plus, minus = model.fk(q + dq), model.fk(q - dq)
            world[:3, i] = (plus.position - minus.position) / (2 * h)
            world[3:, i] = pin.log3(plus.rotation @ minus.rotation.T) / (2 * h)
            tool[:3, i] = rot.T @ world[:3, i]
            tool[3:, i] = pin.log3(minus.rotation.T @ plus.rotation) / (2 * h)
        np.testing.assert_allclose(model.jacobian(q, "world"), world, atol=1e-6)
        np.testing.assert_allclose(model.jacobian(q, "tool"), tool, atol=1e-6)


def test_hmm_arm_matches_appendix_c_and_the_brief() -> None:
    model = RobotModel(HMM_URDF, "tool")
    assert model.joint_names[:2] == ["shoulder_yaw", "shoulder_pitch"]
    assert model.off_chain_joints == ["left_finger_joint", "right_finger_joint"]
    ranges = np.degrees(model.upper - model.lower)
    assert np.all((ranges >= 90) & (ranges <= 140)), ranges
    np.testing.assert_array_equal(model.home, np.zeros(7))  # zero pose is inside every range
    full = model.full_model
    first, second = full.getJointId("shoulder_yaw"), full.getJointId("shoulder_pitch")
    np.testing.assert_allclose(full.jointPlacements[first].translation, [0.9, 0.0, 0.279])
    np.testing.assert_allclose(full.jointPlacements[second].translation, [0.422, 0.0, 0.0])
    sigma = np.linalg.svd(model.jacobian(model.home), compute_uv=False)
    assert sigma.min() > 0.3  # home is well away from singularities
    assert 1.4 < model.fk(model.home).position[1] < 1.8  # the tool reaches toward a wall 1.5-2 m ahead


def test_home_is_mid_range_when_zero_is_outside_the_limits(tmp_path) -> None:
    text = HMM_URDF.read_text().replace('lower="-0.872665" upper="1.483530"', 'lower="0.200000" upper="1.483530"')
    urdf = tmp_path / "shifted.urdf"
    urdf.write_text(text)
    model = RobotModel(urdf, "tool")
    np.testing.assert_allclose(model.home, 0.5 * (model.lower + model.upper))


def test_bad_arm_choices_say_what_to_do() -> None:
    with pytest.raises(ModelError, match=r"choose --tool-link from: .*palm"):
        RobotModel(HMM_URDF, "no_such_link")
    with pytest.raises(ModelError, match="needs >= 6"):
        RobotModel(HMM_URDF, "forearm")
    with pytest.raises(ModelError, match="outside"):
        RobotModel(HMM_URDF, "tool", home=np.full(7, 3.0))


def test_the_rotation_quaternion_is_eigens_and_costs_no_memory() -> None:
    """``quaternion_xyzw`` gives pinocchio's (Eigen's) quaternion of a rotation matrix, every branch of it, without
    ``pin.Quaternion(R)``'s leak (~80 bytes a call: half a megabyte per simulated minute of recording)."""
    from app.robot.robot_model import quaternion_xyzw
    from app.tools.bench.soak import rss_bytes

    rng = np.random.default_rng(3)
    rotations = [pin.Quaternion(*rng.normal(size=4)).normalized().toRotationMatrix() for _ in range(500)]
    rotations += [np.diag([1.0, -1, -1]), np.diag([-1.0, 1, -1]), np.diag([-1.0, -1, 1]), np.eye(3)]
    for rotation in rotations:
        np.testing.assert_allclose(quaternion_xyzw(rotation), pin.Quaternion(rotation).coeffs(), atol=1e-15)
    before = rss_bytes()
    for _ in range(100_000):
        quaternion_xyzw(rotations[0])
    assert rss_bytes() - before < 2e6  # pin.Quaternion(R) grows ~8 MB here

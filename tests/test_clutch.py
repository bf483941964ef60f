"""The master arm's clutch over a real pty: held, the slave's targets freeze while the master moves; released,
the slave continues from where it was frozen, no joint moving more than one encoder count."""

from __future__ import annotations

import numpy as np
import pytest

from app.core.command import Gripper
from drivers.master_arm.calibration import RAD_PER_COUNT
from drivers.master_arm.clutch import BUTTON_CLUTCH, Clutch
from drivers.master_arm.protocol import BUTTON_ACTUATE, BUTTON_TOOL
from tests.device_rigs import MasterArmLink

CLUTCHED = BUTTON_ACTUATE | BUTTON_CLUTCH


@pytest.fixture
def link():
    link = MasterArmLink()
    yield link
    link.close()


def test_clutch_re_engage_moves_no_joint_more_than_one_encoder_count(link) -> None:
    driver = link.driver()
    link.connect(driver)
    try:
        link.arm(driver)
        pose = np.zeros(7)
        targets = []
        for _ in range(10):  # follow the master, one count per frame
            pose = pose + RAD_PER_COUNT
            targets.append(np.array(link.frame(driver, pose).joint_targets))
        frozen = targets[-1]
        for _ in range(12):  # clutched: the operator swings the master back 0.6 rad on every joint
            pose = pose - 0.05
            cmd = link.frame(driver, pose, CLUTCHED)
            assert cmd.enable and cmd.gripper is Gripper.HOLD
            assert np.array_equal(cmd.joint_targets, frozen)
            targets.append(np.array(cmd.joint_targets))
        for _ in range(10):  # released: the slave continues from where it was frozen
            targets.append(np.array(link.frame(driver, pose).joint_targets))
            pose = pose + RAD_PER_COUNT
        steps = np.abs(np.diff(np.array(targets), axis=0)).max(axis=1)
        assert steps.max() <= RAD_PER_COUNT * (1 + 1e-9), steps / RAD_PER_COUNT
        assert np.allclose(targets[-1] - frozen, 9 * RAD_PER_COUNT)  # it follows the master's motion since
        assert driver.clutch.engagements == 1
        tool = link.frame(driver, pose, BUTTON_ACTUATE | BUTTON_TOOL)
        assert tool.gripper is Gripper.OPEN  # unclutched, the tool button works again
    finally:
        driver.disconnect()


def test_the_clutch_keeps_targets_within_the_limits() -> None:
    clutch = Clutch(np.full(2, -1.0), np.full(2, 1.0))
    clutch.targets(np.array([0.9, 0.0]), 0)
    clutch.targets(np.array([-0.5, 0.0]), BUTTON_CLUTCH)  # held while the master moves back 1.4 rad
    assert np.allclose(clutch.targets(np.array([-0.5, 0.0]), 0), [0.9, 0.0])
    assert np.allclose(clutch.targets(np.array([0.0, 0.0]), 0), [1.0, 0.0])  # 1.4 rad on, clipped at the limit


def test_clutched_the_master_feels_no_force_and_after_it_the_walls_follow_the_slave(link) -> None:
    import time

    from app.core.feedback import Feedback
    from drivers.master_arm.force_feedback import ForceFeedbackLaw

    law = ForceFeedbackLaw(wall_width_deg=10.0, wall_stiffness_nm_per_rad=2.0, wall_damping_nms_per_rad=0.0,
                           max_torque_nm=0.5)
    driver = link.driver(downlink_hz=1000.0, force_feedback=law)
    link.connect(driver)

    def force(pose: np.ndarray, buttons: int) -> float:
        link.frame(driver, pose, buttons)
        time.sleep(0.0015)  # the next downlink slot
        driver.send_feedback(Feedback(0.0))
        state = driver.feedback_state()
        return state["force_feedback"] * max(abs(v) for k, v in state.items() if k.startswith("torque"))

    try:
        link.arm(driver)
        near_limit = np.r_[1.95, np.zeros(6)]  # 3 deg inside the slave's 2 rad limit: in the wall
        assert force(near_limit, BUTTON_ACTUATE) > 0
        assert force(near_limit, CLUTCHED) == 0.0  # clutched: nothing pushes the hand
        assert force(np.zeros(7), CLUTCHED) == 0.0
        assert force(np.zeros(7), BUTTON_ACTUATE) > 0  # re-anchored: the slave still sits at the wall
    finally:
        driver.disconnect()

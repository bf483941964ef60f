"""Foreign arms: fingers are found by structure, and an arm without a gripper still runs (no grasping)."""

from __future__ import annotations

from pathlib import Path

import pybullet_data
import pytest

from app.cli.main import main as cli_main
from app.core.config import DEFAULT_URDF
from app.robot.physics import Sim
from app.robot.robot_model import RobotModel
from app.session.grasp import GraspManager

DATA = Path(pybullet_data.getDataPath())
IIWA = DATA / "kuka_iiwa" / "model.urdf"
PANDA = DATA / "franka_panda" / "panda.urdf"


@pytest.mark.parametrize(("urdf", "tool", "fingers"), [
    (DEFAULT_URDF, "tool", ["left_finger_joint", "right_finger_joint"]),
    (PANDA, "panda_hand", ["panda_finger_joint1", "panda_finger_joint2"]),
    (IIWA, "lbr_iiwa_link_7", []),
])
def test_fingers_are_the_prismatic_joints_below_the_hand(urdf, tool, fingers) -> None:
    sim = Sim(RobotModel(urdf, tool, None))
    try:
        assert sim.finger_names == fingers
        grasp = GraspManager(sim, [])
        assert grasp.enabled == (len(fingers) == 2)
        assert grasp.enabled or "grasping off" in grasp.reason
    finally:
        sim.close()


def test_an_arm_without_a_gripper_runs_a_session(tmp_path) -> None:
    metrics = tmp_path / "m.json"
    assert cli_main(["--headless", "--world", "empty", "--driver", "scripted", "--urdf", str(IIWA), "--tool-link",
                     "lbr_iiwa_link_7", "--actuators", "ideal", "--duration", "1", "--no-progress",
                     "--metrics-out", str(metrics)]) == 0
    assert metrics.is_file()

"""The loop's feedback to the operator's device: the contact wrench and grip force from PyBullet's contacts, and
what a real driver sent down recorded under /feedback/<driver>/ (the master arm over a pty in a session)."""

from __future__ import annotations

import numpy as np
import pytest

from app.core.command import OperatorCommand, stop_command
from app.core.config import SessionConfig
from app.core.feedback import Feedback
from app.robot.robot_model import RobotModel
from app.session.context import TickContext
from app.session.hooks import SessionHook
from app.session.loop import Session
from drivers.base import Driver, Health, HealthState
from drivers.master_arm.driver import MasterArmDriver
from drivers.master_arm.emulator import Streamer
from drivers.master_arm.protocol import BUTTON_ACTUATE
from tests.conftest import HMM_URDF
from tests.device_rigs import MasterArmLink

BOX_KG, BOX_HALF_M = 2.0, 0.025


class StillOperator(Driver):
    """Commands no motion and keeps every Feedback it is sent."""

    name = "still"

    def __init__(self) -> None:
        self.feedback: list[Feedback] = []

    def connect(self) -> None:
        pass

    def disconnect(self) -> None:
        pass

    def poll(self, now_s: float, obs: object) -> OperatorCommand | None:
        return stop_command(now_s)

    @property
    def health(self) -> Health:
        return Health(HealthState.OK)

    def send_feedback(self, feedback: Feedback) -> None:
        self.feedback.append(feedback)


def test_a_box_resting_on_the_palm_is_felt_as_its_weight_about_the_tool() -> None:
    operator = StillOperator()
    with Session(SessionConfig(duration_s=None), driver=operator) as session:
        c, palm = session.sim.client, session.sim.joint_ids[-1]
        top = c.getAABB(session.sim.arm_id, palm)[1][2]  # at home the palm's top face is level
        where = np.array([1.2, 1.35, top + BOX_HALF_M])  # beside the fingers, on the palm
        shape = c.createCollisionShape(c.GEOM_BOX, halfExtents=[BOX_HALF_M] * 3)
        c.createMultiBody(baseMass=BOX_KG, baseCollisionShapeIndex=shape, basePosition=where.tolist())
        for _ in range(50):  # 0.5 s: the box settles
            session.tick()
        feedback, tool = operator.feedback[-1], session.kinematics.pose
        weight = np.array([0.0, 0.0, -BOX_KG * 9.81])  # [N]
        moment = np.cross(where - tool.position, weight)  # [N m] about the tool origin
        wrench = np.array(feedback.contact_wrench_world)
        assert feedback.in_contact and wrench[:3] == pytest.approx(weight, abs=0.3)
        assert wrench[3:] == pytest.approx(moment, abs=0.1)
        assert np.array(feedback.contact_wrench_tool) == pytest.approx(
            np.concatenate([tool.rotation.T @ wrench[:3], tool.rotation.T @ wrench[3:]]))
        jac = np.array(feedback.tool_jacobian)
        assert jac.shape == (6, 7) and jac == pytest.approx(session.kinematics.jacobian)
        assert feedback.gripper_force_n == 0.0  # nothing between the fingers


class Silent(StillOperator):
    """The same operator on a device that shows nothing: it keeps the base class's ``send_feedback``."""

    send_feedback = Driver.send_feedback


class Keep(SessionHook):
    """Keeps every tick's context, to read its feedback only after the run."""

    def __init__(self) -> None:
        self.ticks: list[TickContext] = []

    def after_tick(self, ctx: TickContext) -> None:
        self.ticks.append(ctx)


def _box_on_the_palm(driver: Driver, hooks: list[SessionHook]) -> None:
    with Session(SessionConfig(duration_s=None), driver=driver, hooks=hooks) as session:
        c, palm = session.sim.client, session.sim.joint_ids[-1]
        top = c.getAABB(session.sim.arm_id, palm)[1][2]
        shape = c.createCollisionShape(c.GEOM_BOX, halfExtents=[BOX_HALF_M] * 3)
        c.createMultiBody(baseMass=BOX_KG, baseCollisionShapeIndex=shape, basePosition=[1.2, 1.35, top + BOX_HALF_M])
        for _ in range(30):  # the box lands and settles: the wrench changes from tick to tick
            session.tick()


def test_a_hook_reading_feedback_late_gets_what_a_device_would_have_been_sent_that_tick() -> None:
    sent, kept = StillOperator(), Keep()
    _box_on_the_palm(sent, [])
    _box_on_the_palm(Silent(), [kept])  # nobody takes feedback: the loop builds it when a hook reads it
    late = [ctx.feedback for ctx in kept.ticks]  # read after the run, long after each tick's physics
    assert late == sent.feedback and late[-1].contact_wrench_world[2] < -10.0  # the box's weight, as sent
    assert len({f.contact_wrench_world for f in late}) > 5  # tick by tick values, not the last tick's


def test_the_grip_force_while_the_scripted_operator_holds_the_pin() -> None:
    cfg = SessionConfig(world="pin_place", driver="scripted", duration_s=None)
    with Session(cfg) as session:
        sent: list[Feedback] = []
        inner = session.driver.send_feedback
        session.driver.send_feedback = lambda f: (sent.append(f), inner(f))  # observe, the driver still gets it
        while not (sent and sent[-1].holding) and len(sent) < 2000:
            session.tick()
        for _ in range(20):
            session.tick()
    assert sent[-1].holding and sent[-1].gripper_force_n > 50.0  # both fingers squeeze the pin
    assert all(f.gripper_force_n == 0.0 for f in sent[:50])  # the fingers touch nothing at the start


def test_what_the_master_arm_was_sent_is_recorded(tmp_path) -> None:
    from app.recording.read import read_series

    robot = RobotModel(HMM_URDF, "tool")
    link = MasterArmLink()
    driver = MasterArmDriver(tuple(robot.joint_names), robot.lower, robot.upper, robot.home, port=link.port.name)
    rrd = tmp_path / "feedback.rrd"
    streamer = Streamer(link.emulator, link.port).start()
    try:
        session = Session(SessionConfig(driver="master_arm", duration_s=None, record_path=rrd), driver=driver)
    finally:
        streamer.stop()
    near = np.zeros(7)
    near[3] = robot.upper[3] - robot.home[3] - np.radians(3.0)  # the master's elbow 3 degrees inside its limit
    with session:
        for tick in range(60):
            link.pose.angles = near * min(1.0, tick / 30)
            link.pose.buttons = BUTTON_ACTUATE if tick >= 2 else 0
            link.port.write(link.emulator.wire_bytes(streamer.elapsed_s + 0.01 * tick))
            assert link.port.wait_readable(1.0)
            session.tick()
            link.port.read()  # the downlink: the device end drains it
    values = {path.rsplit("/", 1)[1]: list(v[:, 0]) for path, (_, v) in read_series(rrd).items()
              if path.startswith("/feedback/master_arm/")}
    assert values["interface_light"][-1] == 2.0 and values["led_r"][-1] == 255.0  # actuated: orange
    assert values["force_feedback"][-1] == 1.0 and values["torque_3_nm"][-1] < -0.05  # the wall pushes back
    assert values["torque_3_nm"][0] == 0.0 and all(v == 0.0 for v in values["torque_0_nm"])

"""The loop's per-tick :class:`~app.core.feedback.Feedback`, built only when someone takes it.

A driver whose class keeps the base class's ``send_feedback`` (the scripted operator, replay) is sent nothing;
the tick's feedback is then built only if a hook reads ``TickContext.feedback``, from values taken when the
tick ran (its lights, safety result, observation, Jacobian and the contact points of that physics step), so
it is the value a device would have been sent that tick, whenever it is read.
"""

from __future__ import annotations

import numpy as np

from app.control.safety import SafetyResult
from app.core.command import Gripper
from app.core.feedback import Feedback, LightState
from app.core.observation import Observation
from app.robot.contact import ContactSensor
from app.robot.robot_model import RobotModel
from app.session.context import KinematicState
from app.session.injection import InjectedDriver
from app.session.pedal import PedalDriver
from drivers.base import Driver


def takes_feedback(driver: Driver) -> bool:
    """True when ``driver``, or the driver a pedal or an injected link wraps, has a ``send_feedback`` of its own
    (its class's or one set on it; the base class's does nothing)."""
    while isinstance(driver, (InjectedDriver, PedalDriver)) and "send_feedback" not in getattr(driver, "__dict__", ()):
        driver = driver.inner
    return type(driver).send_feedback is not Driver.send_feedback or "send_feedback" in getattr(driver, "__dict__", ())


def build_feedback(robot: RobotModel, contacts: ContactSensor, time_s: float, interface: LightState,
                   manipulator: LightState, fault: bool, result: SafetyResult, obs: Observation, gripper: Gripper,
                   held: tuple[int, int] | None, estop: bool, kin: KinematicState,
                   points: tuple[tuple, tuple]) -> Feedback:
    """One tick's feedback from that tick's values: the lights, the safety ``result``, the observation, the
    gripper request, the held object's (body id, link index) or None, the e-stop, the kinematic state and the
    contact points of the step (``ContactSensor.points``); it reads nothing that changes later."""
    severity = result.severity if 0.0 <= result.severity <= 1.0 else 1.0
    distance = tuple(np.minimum(obs.q - robot.lower, robot.upper - obs.q).tolist())  # [rad] to the nearer limit
    touch = contacts.read(kin.pose.position, kin.pose.rotation, held, points)
    return Feedback(time_s, interface, manipulator, result.limiter, severity, distance, obs.in_contact, gripper,
                    held is not None, estop, fault, tuple(touch.wrench_world.tolist()),
                    tuple(touch.wrench_tool.tolist()), tuple(map(tuple, kin.jacobian.tolist())), touch.grip_force_n)

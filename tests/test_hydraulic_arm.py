"""The hydraulic backend on the hmm arm: holding, sizing, encoders, telemetry, teleop fidelity, speed limits,
overload, couplings and models in the loop."""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from app.actuation.actuators import ACTUATORS
from app.actuation.actuators.base import JointCommand
from app.actuation.actuators.config import HydraulicConfig
from app.actuation.actuators.hydraulic import HydraulicActuators
from app.actuation.hydraulics import Drives, arm_drives, load_config
from app.core.config import SessionConfig
from app.core.errors import ConfigError, UnknownNameError
from app.robot.physics import Sim
from app.robot.robot_model import RobotModel
from app.session.loop import Session
from tests.conftest import HMM_URDF, IIWA_URDF, ConstantDriver

LSB = 2 * math.pi / 1024
ELBOW = 3


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel(HMM_URDF, "tool")


@pytest.fixture
def sim(robot: RobotModel) -> Iterator[Sim]:
    s = Sim(robot)
    s.reset_arm(robot.home)
    yield s
    s.close()


def run(sim: Sim, act: HydraulicActuators, steps: int) -> None:
    for _ in range(steps):
        act.before_step(sim)
        sim.step()


def session(cfg_path: Path | None = None, **fields: object) -> Session:
    limits = {k: fields.pop(k) for k in ("max_linear_mps", "max_angular_radps") if k in fields}
    cfg = SessionConfig(actuators="hydraulic", duration_s=None, actuator_config=HydraulicConfig(config_path=cfg_path),
                        **limits)
    return Session(cfg, driver=ConstantDriver(**fields))


def test_registered_factory_takes_the_session_config() -> None:
    act = ACTUATORS.get("hydraulic")(SessionConfig(actuators="hydraulic", controller="pid", control_hz=250.0))
    assert isinstance(act, HydraulicActuators) and act.controller_name == "pid" and act.control_hz == 250.0
    with pytest.raises(UnknownNameError, match="choose one of: bang_bang, damped, pid, rate"):
        HydraulicActuators(controller="fuzzy")
    with pytest.raises(UnknownNameError, match="full, pressure, simple"):
        HydraulicActuators(model="ideal")


def test_control_rate_above_the_physics_rate_is_rejected(sim: Sim) -> None:
    with pytest.raises(ConfigError, match="exceeds the physics rate 1000 Hz"):
        HydraulicActuators(control_hz=5000.0).attach(sim)


def test_sizing_holds_itself_and_300kg_with_margin_but_not_3000kg(robot: RobotModel) -> None:
    drives = Drives(arm_drives(load_config(), robot, False), "full", robot.lower, robot.upper)
    rng = np.random.default_rng(0)
    worst = np.zeros(robot.n)
    for _ in range(500):
        q = robot.random_q(rng)
        gravity = pin.computeGeneralizedGravity(robot.model, robot.data, q)
        payload = robot.jacobian(q)[:3].T @ np.array([0.0, 0.0, 300.0 * 9.81])
        worst = np.maximum(worst, np.abs(gravity + payload) / drives.capacity(q))
    assert worst.max() < 1 / 1.3  # >= 30 % margin on every joint at every pose
    q = robot.home
    heavy = np.abs(pin.computeGeneralizedGravity(robot.model, robot.data, q)
                   + robot.jacobian(q)[:3].T @ np.array([0.0, 0.0, 3000.0 * 9.81]))
    assert np.any(heavy > drives.capacity(q))
    assert np.all(drives.no_load_speed(q) >= robot.velocity_limit)


def test_arm_holds_itself_with_valves_closed_and_reports_telemetry(sim: Sim, robot: RobotModel) -> None:
    act = HydraulicActuators()
    act.attach(sim)
    tool0 = robot.fk(sim.joint_state().q).position
    run(sim, act, 1000)
    assert np.linalg.norm(robot.fk(sim.joint_state().q).position - tool0) < 1e-3
    tel = act.telemetry()
    assert set(tel) == {"valves", "hydraulics/pressure", "hydraulics/flow", "hydraulics/supply", "joints/torque",
                        "joints/load_rnea", "encoders", "hydraulics/gripper_force"}
    assert tel["valves"].shape == (8,) and np.all(np.abs(tel["valves"] - 0.5) < 0.01)  # 0.5 = closed
    assert tel["hydraulics/pressure"].shape == (8,) and tel["joints/torque"].shape == (7,)
    assert tel["joints/load_rnea"].shape == (7,)
    assert np.all(np.abs(tel["encoders"] - 512) <= 3)  # the home pose is every joint's zero
    hold = pin.computeGeneralizedGravity(robot.model, robot.data, robot.home)
    assert tel["joints/torque"] == pytest.approx(hold, abs=0.02 * np.abs(hold).max())
    assert act.drain_events() == []


def test_controller_sees_the_encoders_not_the_true_angle(sim: Sim, robot: RobotModel, tmp_path: Path) -> None:
    """A 5-tick calibration error on the elbow encoder: the PID holds the *reading*, so the joint sits 5 LSB off."""
    path = tmp_path / "offset.toml"
    path.write_text("[encoders]\noffset_ticks = [0, 0, 0, 5, 0, 0, 0]\njitter_lsb_std = 0.0\n"
                    "[controllers.pid]\ndeadband_rad = 0.0\n")  # raised to the 1.5-count hold band
    act = HydraulicActuators(controller="pid", config_path=path)
    act.attach(sim)
    act.command(JointCommand(qd=np.zeros(robot.n), q_target=robot.home.copy()))
    run(sim, act, 1500)
    assert sim.joint_state().q[ELBOW] == pytest.approx(-5 * LSB, abs=1.5 * LSB)
    assert act.measured_q()[ELBOW] == pytest.approx(0.0, abs=1.5 * LSB)


def test_gripper_valve_drives_both_fingers_and_grips_at_supply_pressure(sim: Sim, robot: RobotModel) -> None:
    act = HydraulicActuators()
    act.attach(sim)
    act.command(JointCommand(qd=np.zeros(robot.n), gripper=1.0))
    run(sim, act, 400)
    opened = [s[0] for s in sim.client.getJointStates(sim.arm_id, sim.finger_ids)]
    assert opened[0] == pytest.approx(0.04, abs=0.01) and opened[1] == pytest.approx(opened[0], abs=1e-3)
    assert act.valves()[7] > 0.5
    act.command(JointCommand(qd=np.zeros(robot.n), gripper=-1.0))
    run(sim, act, 1500)
    assert sim.joint_state().finger_travel_m < 0.005  # closed on its stop ...
    assert act.drives.model.pressure[7] == pytest.approx(-act.drives.arrays.supply[7], rel=0.05)  # ... at full force


def test_single_axis_teleop_has_under_5_percent_off_axis_motion_at_10_poses() -> None:
    rng = np.random.default_rng(7)
    with session(enable=True, twist=(0.0,) * 6) as s:
        cfg, r = s.cfg, s.robot
        norm = np.array([cfg.max_linear_mps] * 3 + [cfg.max_angular_radps] * 3)
        ratios = []
        for k in range(10):
            q0 = np.clip(r.home + rng.uniform(-0.35, 0.35, r.n), r.lower + 0.3, r.upper - 0.3)
            axis = k % 6
            twist = [0.0] * 6
            twist[axis] = 0.4
            s.driver.fields["twist"] = tuple(twist)
            s.teleport(q0)
            for i in range(120):
                obs = s.tick()
                assert obs.limiter == ""
                if i == 39:  # steady state from 0.4 s on
                    p0, r0 = obs.tool_position.copy(), obs.tool_rotation.copy()
            moved = np.concatenate([obs.tool_position - p0, pin.log3(obs.tool_rotation @ r0.T)]) / norm
            assert moved[axis] == pytest.approx(0.4 * 0.8, rel=0.05)  # the commanded speed for 0.8 s
            ratios.append(np.linalg.norm(np.delete(moved, axis)) / moved[axis])
        assert max(ratios) <= 0.05, ratios
        assert not [e for e in s.metrics.events if e["kind"] == "overload"]


def test_a_step_command_never_drives_a_joint_past_its_speed_limit() -> None:
    with session(enable=True, twist=(1.0, 0, 0, 0, 0, 0), max_linear_mps=1.0, max_angular_radps=1.5) as s:
        r = s.robot
        worst = 0.0
        for twist in ((1.0, 0, 0, 0, 0, 0), (0, 0, -1.0, 0, 0, 0), (0, 0, 0, 0, 0, 1.0)):
            s.driver.fields["twist"] = twist
            s.teleport(r.home)
            saw_limiter = False
            for _ in range(60):
                obs = s.tick()
                saw_limiter |= obs.limiter == "velocity"
                worst = max(worst, float(np.max(np.abs(s.sim.joint_state().qd) / r.velocity_limit)))
            assert saw_limiter  # the command asked for more than the joints can give
        assert worst <= 1.0


def test_overload_raises_the_event_and_the_arm_does_not_rise() -> None:
    with session(enable=True, twist=(0.0, 0.0, 0.4, 0.0, 0.0, 0.0)) as s:
        s.sim.client.changeDynamics(s.sim.arm_id, s.sim.link_index["palm"], mass=30.0 + 700.0)
        s.teleport(s.robot.home)
        z0 = s.observation.tool_position[2]
        heights = [s.tick().tool_position[2] for _ in range(100)]
        overloads = [e for e in s.metrics.events if e["kind"] == "overload"]
    assert overloads and "elbow" in overloads[0]["text"]
    assert max(heights) <= z0 + 1e-3 and heights[-1] < z0 - 0.01  # asked up, it sags


def test_simple_model_ignores_the_load_the_full_model_cannot_lift(robot: RobotModel) -> None:
    """The seed's finding in the arm: the simple model lifts 3000 kg as if it were nothing."""
    out = {}
    for model in ("simple", "full"):
        s = Sim(robot)
        s.reset_arm(robot.home)
        s.client.changeDynamics(s.arm_id, s.link_index["palm"], mass=3000.0)
        act = HydraulicActuators(model=model)
        act.attach(s)
        qd = np.zeros(robot.n)
        qd[ELBOW] = 0.2  # elbow up lifts the forearm (pointing forward at home)
        act.command(JointCommand(qd=qd))
        run(s, act, 500)
        out[model] = s.joint_state().qd[ELBOW]
        s.close()
    assert out["simple"] == pytest.approx(0.2, rel=0.1)
    assert out["full"] < 0.0  # overloaded: the elbow runs backwards


def test_cylinder_driven_elbow_moves_through_its_linkage(sim: Sim, robot: RobotModel, tmp_path: Path) -> None:
    path = tmp_path / "cylinder.toml"
    path.write_text('[joints.elbow]\ndrive = "cylinder"\narea_m2 = 6.2e-3\nstroke_m = 0.462\na_m = 0.25\nb_m = 0.75\n'
                    'd_m = 0.5255\nangle_at_zero_rad = 1.27\narea_gradient_m = 0.0139\nline_volume_m3 = 8.0e-4\n'
                    'leakage_m3_per_s_pa = 3.9e-13\n')
    act = HydraulicActuators(config_path=path)
    act.attach(sim)
    assert act.drives.specs[ELBOW].drive == "cylinder"
    run(sim, act, 500)
    assert abs(sim.joint_state().q[ELBOW]) < 3 * LSB  # holds
    qd = np.zeros(robot.n)
    qd[ELBOW] = 0.3
    act.command(JointCommand(qd=qd))
    run(sim, act, 1000)
    assert sim.joint_state().qd[ELBOW] == pytest.approx(0.3, rel=0.1)
    assert sim.joint_state().q[ELBOW] == pytest.approx(0.3 * 0.9, rel=0.15)  # ramp and lag cost ~0.1 s


def test_a_joint_table_for_a_missing_joint_is_an_error_and_other_arms_are_auto_sized(sim: Sim,
                                                                                     tmp_path: Path) -> None:
    path = tmp_path / "typo.toml"
    path.write_text("[joints.elbo]\ngear_ratio = 30.0\n")
    with pytest.raises(ConfigError, match=r"tables \['elbo'\] for joints this arm does not have; its joints are: "
                                          "shoulder_yaw"):
        HydraulicActuators(config_path=path).attach(sim)
    iiwa = RobotModel(IIWA_URDF, "lbr_iiwa_link_7")
    other = Sim(iiwa)
    try:
        other.reset_arm(iiwa.home)
        act = HydraulicActuators()
        act.attach(other)
        capacity = act.drives.capacity(iiwa.home)
        assert act.k == 7 and capacity == pytest.approx(iiwa.effort_limit)  # sized from the URDF limits
        q0 = other.joint_state().q
        run(other, act, 300)
        assert np.abs(other.joint_state().q - q0).max() < 0.01
    finally:
        other.close()

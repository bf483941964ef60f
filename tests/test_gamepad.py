"""The gamepad driver on a real SDL virtual game controller (pygame's libSDL2 through ctypes; skipped without it)."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np
import pytest

from app.core.command import Frame, Gripper, Mode, OperatorCommand
from app.core.errors import ConfigError, UnknownNameError
from app.core.feedback import Feedback, LightState
from app.core.observation import Observation
from drivers.base import DriverContext, HealthState
from drivers.gamepad import PLUGIN, GamepadConfig, GamepadDriver, load_mapping
from drivers.gamepad.signal import Bands
from tests.sdl_virtual import VirtualPad

JOINTS = ("shoulder_yaw", "shoulder_pitch", "upper_arm_roll", "elbow", "forearm_roll", "wrist_pitch", "wrist_yaw")
X, Y, Z, RX, RY, RZ = range(6)


class Rig:
    """A connected driver, its virtual pad and a loop clock advancing 10 ms per poll."""

    def __init__(self, pad: VirtualPad, mapping: str = "mk2") -> None:
        self.pad = pad
        self.driver = GamepadDriver(load_mapping(mapping), JOINTS)
        self.now_s = 0.0
        self.driver.connect()

    def poll(self, obs: Observation | None = None) -> OperatorCommand:
        self.now_s += 0.01
        cmd = self.driver.poll(self.now_s, obs)
        assert cmd is not None and cmd.timestamp_s == self.now_s
        return cmd

    def tap(self, button: str) -> OperatorCommand:
        self.pad.set_button(button, True)
        self.poll()
        self.pad.set_button(button, False)
        return self.poll()

    def arm(self) -> OperatorCommand:
        """Press the dead-man afresh (release, poll, press, poll)."""
        self.pad.set_button("leftshoulder", False)
        self.poll()
        self.pad.set_button("leftshoulder", True)
        return self.poll()


@pytest.fixture
def pad() -> Iterator[VirtualPad]:
    p = VirtualPad().attach()
    yield p
    p.detach()


@pytest.fixture
def make_rig() -> Iterator[Callable[..., Rig]]:
    rigs: list[Rig] = []

    def make(pad: VirtualPad, mapping: str = "mk2") -> Rig:
        rigs.append(Rig(pad, mapping))
        rigs[-1].poll()  # the pad is found and calibrated
        return rigs[-1]

    yield make
    for rig in rigs:
        rig.driver.disconnect()


def obs(limiter: str = "", severity: float = 0.0, in_contact: bool = False) -> Observation:
    return Observation(time_s=0.0, q=np.zeros(7), qd=np.zeros(7), tool_position=np.zeros(3),
                       tool_rotation=np.eye(3), limiter=limiter, severity=severity, in_contact=in_contact)


def unit(axis: int, sign: float) -> tuple[float, ...]:
    out = [0.0] * 6
    out[axis] = sign
    return tuple(out)


MK2_CONTROLS = [  # (input, value, task axis, sign): the layout printed in mk2.toml
    ("rightx", 1.0, X, 1.0), ("rightx", -1.0, X, -1.0), ("righty", -1.0, Y, 1.0), ("righty", 1.0, Y, -1.0),
    ("righttrigger", 1.0, Z, 1.0), ("lefttrigger", 1.0, Z, -1.0), ("lefty", -1.0, RX, -1.0),
    ("dpright", 1.0, RY, 1.0), ("dpleft", 1.0, RY, -1.0), ("leftx", -1.0, RZ, 1.0), ("leftx", 1.0, RZ, -1.0),
]


@pytest.mark.parametrize(("control", "value", "axis", "sign"), MK2_CONTROLS)
def test_mk2_each_input_moves_its_task_axis_with_its_sign(pad, make_rig, control, value, axis, sign) -> None:
    rig = make_rig(pad)
    rig.arm()
    if control.startswith("dp"):
        pad.set_button(control, True)
    else:
        pad.set_axis(control, value)
    cmd = rig.poll()
    assert cmd.enable and cmd.mode is Mode.TWIST and cmd.frame is Frame.BASE
    assert cmd.twist == pytest.approx(unit(axis, sign))


def test_mk2_all_six_axes_at_once(pad, make_rig) -> None:
    rig = make_rig(pad)
    rig.arm()
    for control, value in (("rightx", 1.0), ("righty", -1.0), ("righttrigger", 1.0), ("lefty", 1.0),
                           ("leftx", -1.0)):
        pad.set_axis(control, value)
    pad.set_button("dpright", True)
    assert rig.poll().twist == pytest.approx((1.0, 1.0, 1.0, 1.0, 1.0, 1.0))


def test_mk1_stick_click_switches_translation_to_rotation(pad, make_rig) -> None:
    rig = make_rig(pad, "mk1")
    rig.arm()
    pad.set_axis("rightx", 1.0)
    assert rig.poll().twist == pytest.approx(unit(X, 1.0))
    pad.set_axis("rightx", 0.0)
    rig.tap("rightstick")
    assert not rig.poll().enable  # a layer switch takes effect on the next dead-man press
    rig.arm()
    pad.set_axis("rightx", 1.0)
    assert rig.poll().twist == pytest.approx(unit(RY, 1.0))
    pad.set_axis("rightx", 0.0)
    pad.set_axis("righttrigger", 1.0)
    assert rig.poll().twist == pytest.approx(unit(RZ, 1.0))


def test_bands_deadband_fine_coarse_with_coarse_gain_five_times_fine(pad, make_rig) -> None:
    rig = make_rig(pad)
    rig.arm()

    def forward(deflection: float) -> float:
        pad.set_axis("righty", -deflection)
        return rig.poll().twist[Y]

    assert forward(0.05) == 0.0 and forward(0.09) == 0.0  # deadband 0.10
    fine = (forward(0.50) - forward(0.20)) / 0.30
    coarse = (forward(0.95) - forward(0.70)) / 0.25
    assert coarse / fine == pytest.approx(5.0, rel=1e-3)
    assert forward(0.599) == pytest.approx(forward(0.601), abs=3e-3)  # continuous at the band edge
    assert forward(1.0) == 1.0
    assert forward(0.20) == pytest.approx(0.04, abs=1e-4)  # fine gain 1 / (0.5 + 5 * 0.4) = 0.4


def test_band_thresholds_and_ratio_are_configurable() -> None:
    bands = Bands(deadband=0.2, coarse=0.5, coarse_gain_ratio=3.0)
    assert bands.apply(0.19) == 0.0 and bands.apply(1.0) == 1.0 and bands.apply(-1.0) == -1.0
    assert bands.coarse_gain == pytest.approx(3.0 * bands.fine_gain)
    assert bands.apply(0.4) == pytest.approx(0.2 / (0.3 + 3.0 * 0.5))


def test_zero_calibration_subtracts_the_resting_offset(make_rig) -> None:
    with VirtualPad() as pad:
        pad.set_axis("righty", -0.15)  # a stick resting off centre (within the rest limit 0.25)
        rig = make_rig(pad)
        rig.arm()
        assert rig.poll().twist[Y] == 0.0  # uncalibrated, -0.15 would be in the fine band
        pad.set_axis("righty", -(0.15 + 0.85 * 0.30))  # 30 % of the remaining travel
        assert rig.poll().twist[Y] == pytest.approx(0.08, abs=2e-4)
        pad.set_axis("righty", -1.0)
        assert rig.poll().twist[Y] == 1.0
        rig.driver.disconnect()


def test_calibration_refuses_a_stick_not_at_rest_until_recalibrated(make_rig) -> None:
    with VirtualPad() as pad:
        pad.set_axis("rightx", 0.6)
        rig = make_rig(pad)
        health = rig.driver.health
        assert health.state is HealthState.FAULT and "refused" in health.message and "rightx" in health.message
        assert not rig.arm().enable
        pad.set_axis("rightx", 0.0)
        rig.tap("back")
        assert rig.driver.health.state is HealthState.OK
        rig.arm()
        pad.set_axis("rightx", 1.0)
        assert rig.poll().twist == pytest.approx(unit(X, 1.0))
        rig.driver.disconnect()


def test_no_deadman_no_motion_and_a_deadman_held_at_start_is_no_press(make_rig) -> None:
    with VirtualPad() as pad:
        pad.set_button("leftshoulder", True)
        rig = make_rig(pad)
        pad.set_axis("righty", -1.0)
        assert not rig.poll().enable  # held before the driver saw the pad: not a press
        cmd = rig.arm()
        assert cmd.enable and cmd.twist[Y] == 1.0
        pad.set_button("leftshoulder", False)
        cmd = rig.poll()
        assert not cmd.enable and cmd.twist == (0.0,) * 6
        rig.driver.disconnect()


def test_unplug_stops_within_one_poll_and_replug_needs_a_fresh_deadman(make_rig) -> None:
    pad = VirtualPad().attach()
    rig = make_rig(pad)
    rig.arm()
    pad.set_axis("righty", -1.0)
    assert rig.poll().enable
    pad.detach()
    cmd = rig.poll()
    assert not cmd.enable and cmd.twist == (0.0,) * 6
    assert rig.driver.health.state is HealthState.DISCONNECTED
    assert rig.driver.raw_state()["connected"] == 0.0
    pad.attach()
    pad.set_button("leftshoulder", True)  # held while plugging back in
    rig.poll()
    pad.set_axis("righty", -1.0)
    assert not rig.poll().enable and not rig.poll().enable
    assert rig.arm().enable
    pad.detach()


def test_pad_plugged_in_after_start_is_picked_up(make_rig) -> None:
    rig = Rig(VirtualPad())  # connect with no pad present
    assert rig.driver.health.state is HealthState.DISCONNECTED
    assert not rig.poll().enable
    with VirtualPad() as pad:
        rig.pad = pad
        rig.poll()
        assert rig.driver.health.state is HealthState.OK
        rig.arm()
        pad.set_axis("rightx", 1.0)
        assert rig.poll().twist[X] == 1.0
        rig.driver.disconnect()


def test_estop_latches_until_reset_and_then_needs_a_fresh_deadman(pad, make_rig) -> None:
    rig = make_rig(pad)
    rig.arm()
    pad.set_axis("righty", -1.0)
    assert rig.poll().enable
    rig.tap("b")
    assert not rig.poll().enable
    assert rig.driver.health.state is HealthState.FAULT and "start" in rig.driver.health.message
    assert not rig.arm().enable  # latched: the dead-man does nothing
    rig.tap("start")
    assert not rig.poll().enable  # reset, but the dead-man was held through it
    assert rig.arm().enable


def test_estop_latch_survives_unplugging(make_rig) -> None:
    pad = VirtualPad().attach()
    rig = make_rig(pad)
    rig.tap("b")
    pad.detach()
    rig.poll()
    pad.attach()
    rig.poll()
    assert not rig.arm().enable and rig.driver.health.state is HealthState.FAULT
    rig.tap("start")
    assert rig.arm().enable
    pad.detach()


def test_mode_switch_to_joint_jog_and_joint_select(pad, make_rig) -> None:
    rig = make_rig(pad)
    cmd = rig.tap("x")
    assert cmd.mode is Mode.JOINT_JOG and cmd.jog == (0.0,) * 7
    rig.tap("dpright")
    rig.tap("dpright")
    rig.arm()
    pad.set_axis("righty", -1.0)
    cmd = rig.poll()
    assert cmd.enable and cmd.jog == (0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0) and cmd.twist == (0.0,) * 6
    assert "upper_arm_roll" in rig.driver.health.message
    pad.set_axis("righty", 0.0)
    rig.tap("dpleft")
    rig.tap("dpleft")
    rig.tap("dpleft")  # wraps from the first joint to the last
    rig.arm()
    pad.set_axis("righty", 1.0)
    assert rig.poll().jog == (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0)
    pad.set_axis("righty", 0.0)
    assert rig.tap("x").mode is Mode.TWIST


def test_frame_switch_toggles_base_and_tool(pad, make_rig) -> None:
    rig = make_rig(pad)
    assert rig.tap("y").frame is Frame.TOOL
    rig.arm()
    pad.set_axis("rightx", 1.0)
    cmd = rig.poll()
    assert cmd.enable and cmd.frame is Frame.TOOL and cmd.twist[X] == 1.0
    pad.set_axis("rightx", 0.0)
    assert rig.tap("y").frame is Frame.BASE


def test_speed_scale_steps_live_without_stopping(pad, make_rig) -> None:
    rig = make_rig(pad)
    rig.arm()
    pad.set_axis("righty", -1.0)
    assert rig.poll().speed_scale == 0.5
    seen = [rig.tap("dpup").speed_scale for _ in range(3)]
    assert seen == [0.75, 1.0, 1.0]
    seen = [rig.tap("dpdown").speed_scale for _ in range(5)]
    assert seen == [0.75, 0.5, 0.25, 0.1, 0.1]
    assert rig.poll().enable  # motion continued through the speed changes


def test_gripper_toggles_close_open(pad, make_rig) -> None:
    rig = make_rig(pad)
    assert rig.poll().gripper is Gripper.HOLD
    assert [rig.tap("rightshoulder").gripper for _ in range(3)] == [Gripper.CLOSE, Gripper.OPEN, Gripper.CLOSE]


def test_rumble_follows_limiter_severity_and_contact(pad, make_rig) -> None:
    rig = make_rig(pad)
    rig.poll(obs(limiter="position", severity=0.4))
    assert pad.rumble_log == []  # polling never rumbles: the loop's feedback does
    rig.driver.send_feedback(Feedback(0.01, limiter="position", severity=0.4))
    assert pad.rumble_log[-1] == pytest.approx((0.0, 0.4), abs=1e-3)
    rig.driver.send_feedback(Feedback(0.02, limiter="singularity", severity=1.0, in_contact=True))
    assert pad.rumble_log[-1] == pytest.approx((0.5, 1.0), abs=1e-3)
    rig.driver.send_feedback(Feedback(0.2))
    assert pad.rumble_log[-1] == (0.0, 0.0)


ORANGE, RED = LightState("actuated", "orange", (255, 140, 0)), LightState("fault", "red", (230, 30, 30))


def test_the_pad_led_shows_the_interface_light_and_is_set_again_after_a_replug(make_rig) -> None:
    pad = VirtualPad(led=True).attach()
    try:
        rig = make_rig(pad)
        assert rig.driver.device.led_supported
        for t, light in enumerate((ORANGE, ORANGE, RED, ORANGE)):
            rig.driver.send_feedback(Feedback(0.01 * t, light))
        assert pad.led_log == [(255, 140, 0), (230, 30, 30), (255, 140, 0)]  # sent on change only
        assert rig.driver.feedback_state()["led_r"] == 255.0
        pad.detach()
        rig.driver.poll(1.0, None)
        pad.attach()
        rig.poll()
        rig.driver.send_feedback(Feedback(1.0, ORANGE))  # the same colour, but a new pad: it is set
        assert pad.led_log[-1] == (255, 140, 0) and len(pad.led_log) == 4
    finally:
        pad.detach()


def test_a_pad_without_an_led_keeps_rumbling(pad, make_rig) -> None:
    rig = make_rig(pad)
    rig.driver.send_feedback(Feedback(0.01, ORANGE, limiter="position", severity=0.5))
    assert not rig.driver.device.led_supported and pad.led_log == []
    assert pad.rumble_log[-1] == pytest.approx((0.0, 0.5), abs=1e-3)
    assert rig.driver.feedback_state() == {"rumble_low": 0.0, "rumble_high": pytest.approx(0.5), "led_r": -1.0,
                                           "led_g": -1.0, "led_b": -1.0}


def test_a_pad_without_rumble_is_not_an_error(make_rig) -> None:
    with VirtualPad(rumble=False) as pad:
        rig = make_rig(pad)
        rig.arm()
        pad.set_axis("rightx", 1.0)
        cmd = rig.poll(obs(limiter="position", severity=0.8))
        rig.driver.send_feedback(Feedback(0.01, limiter="position", severity=0.8))
        assert cmd.enable and rig.driver.health.state is HealthState.OK and not rig.driver.device.rumble_supported
        rig.driver.disconnect()


def test_raw_state_reports_inputs_as_read(pad, make_rig) -> None:
    rig = make_rig(pad)
    pad.set_axis("lefty", -1.0)
    pad.set_axis("righttrigger", 1.0)
    pad.set_button("a", True)
    rig.poll()
    raw = rig.driver.raw_state()
    assert raw["lefty"] == -1.0 and raw["righttrigger"] == 1.0 and raw["a"] == 1.0 and raw["b"] == 0.0
    assert raw["connected"] == 1.0 and len(raw) == 6 + 15 + 1


def test_plugin_settings_and_defaults() -> None:
    ctx = DriverContext(JOINTS, np.zeros(7), np.zeros(7), np.zeros(7), config=GamepadConfig(mapping="mk1"))
    assert PLUGIN.make(ctx).mapping.name == "mk1"
    bare = DriverContext(JOINTS, np.zeros(7), np.zeros(7), np.zeros(7))
    assert PLUGIN.make(bare).mapping.name == "mk2"


# -- mapping files ----------------------------------------------------------------------------------------
MK2_TEXT = load_mapping("mk2").path.read_text()


def write_variant(tmp_path, old: str, new: str) -> str:
    assert old in MK2_TEXT
    path = tmp_path / "variant.toml"
    path.write_text(MK2_TEXT.replace(old, new, 1))
    return str(path)


def line_of(path: str, text: str) -> int:
    return next(i for i, line in enumerate(open(path).read().splitlines(), start=1) if text in line)


def test_unknown_mapping_name_lists_the_valid_ones() -> None:
    with pytest.raises(UnknownNameError, match=r"mk3.*choose one of: mk1, mk2"):
        load_mapping("mk3")


def test_mapping_from_a_file_path(tmp_path, pad, make_rig) -> None:
    path = write_variant(tmp_path, 'x = { axis = "rightx", sign = 1 }', 'x = { axis = "rightx", sign = -1 }')
    rig = Rig(pad, path)
    rig.poll()
    rig.arm()
    pad.set_axis("rightx", 1.0)
    assert rig.poll().twist == pytest.approx(unit(X, -1.0))
    rig.driver.disconnect()


@pytest.mark.parametrize(("old", "new", "line_text", "reason"), [
    ("deadband = 0.10 ", "deadband = = 0.10 ", "deadband = =", "malformed TOML"),
    ('y = { axis = "righty", sign = -1 }', 'y = { axis = "right_y", sign = -1 }', "right_y",
     "'right_y' is not usable here; choose one of: leftx, lefty, rightx, righty"),
    ('y = { axis = "righty", sign = -1 }', 'y = { axis = "righty", sign = 2 }', "sign = 2", "sign must be 1 or -1"),
    ('deadman = "leftshoulder"', 'deadman = "a"', 'deadman = "a"',
     "choose one of: leftshoulder, rightshoulder, lefttrigger, righttrigger"),
    ('frame = "y"', 'frame = "b"', 'frame = "b"', "'b' is bound to more than one action"),
    ('rz = { axis = "leftx", sign = -1 }', 'rz = { axis = "rightx", sign = -1 }', "rz = ",
     "'rightx' is already used by [twist] x"),
    ('rz = { axis = "leftx", sign = -1 }', 'rw = { axis = "leftx", sign = -1 }', "rw = ",
     "unknown key; valid keys: x, y, z, rx, ry, rz"),
    ('mode = "x"', "# no mode", "[buttons]", "[buttons] mode: is required"),
    ("coarse = 0.60 ", "coarse = 0.05 ", "deadband = 0.10", "0 <= deadband < coarse < 1"),
    ("start = 0.5", "start = 0.3", "start = 0.3", "must be one of the steps"),
])
def test_malformed_mapping_is_refused_with_line_and_reason(tmp_path, old, new, line_text, reason) -> None:
    path = write_variant(tmp_path, old, new)
    with pytest.raises(ConfigError) as err:
        load_mapping(path)
    assert f"{path}:{line_of(path, line_text)}:" in str(err.value)
    assert reason in str(err.value)


# -- end to end ---------------------------------------------------------------------------------------------
def test_full_forward_with_deadman_moves_the_tool_forward_only(pad) -> None:
    from app.core.config import SessionConfig
    from app.session.loop import Session

    driver = GamepadDriver(load_mapping("mk2"), JOINTS)
    cfg = SessionConfig(world="empty", driver="gamepad", actuators="ideal", duration_s=2.0)
    with Session(cfg, driver=driver) as session:
        session.tick()  # the pad is found and calibrated at rest
        start = session.observation
        pad.set_button("leftshoulder", True)
        pad.set_axis("righty", -1.0)  # right stick fully up: forward
        for _ in range(100):  # 1 s
            session.tick()
        end = session.observation
    moved = end.tool_position - start.tool_position  # (3,) [m]
    speed = cfg.max_linear_mps * load_mapping("mk2").speed_start  # [m/s]
    assert 0.8 * speed < moved[1] <= 1.01 * speed
    assert np.linalg.norm(moved[[0, 2]]) <= 0.01 * np.linalg.norm(moved)
    turned = np.arccos(np.clip((np.trace(start.tool_rotation.T @ end.tool_rotation) - 1) / 2, -1, 1))  # [rad]
    assert turned <= 0.01 * cfg.max_angular_radps * 1.0

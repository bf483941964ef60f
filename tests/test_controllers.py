"""Joint controllers: their laws, deadband, anti-windup, registry; and the seed's B.4 findings on the rig."""

from __future__ import annotations

import numpy as np
import pytest

from app.actuation.controllers import CONTROLLERS, ControlInput, make_controller
from app.actuation.hydraulics import load_config
from app.core.errors import ConfigError, UnknownNameError
from app.tools.bench.hydraulic_tuning import PidTuning, step_runs, tune_pid

CONFIG = load_config()
GAIN = 0.5  # [spool per rad/s] of the linear test plant inversion


def sample(q: float, q_ref: float, qd: float = 0.0, qd_ref: float = 0.0, dt: float = 1e-3) -> ControlInput:
    """One joint, with a linear plant inversion (spool = GAIN * speed)."""
    return ControlInput(np.array([q]), np.array([qd]), np.array([q_ref]), np.array([qd_ref]), dt,
                        lambda v: GAIN * v, np.ones(1))


def test_registry_has_the_default_and_the_five_dissertation_controllers_and_names_them_on_error() -> None:
    assert set(CONTROLLERS.names()) == {"damped", "rate", "pid", "state_feedback", "sliding_mode", "bang_bang"}
    with pytest.raises(UnknownNameError, match="bang_bang, damped, pid, rate, sliding_mode, state_feedback"):
        make_controller("lqr", 1)
    with pytest.raises(ConfigError, match=r"unknown keys \['kp'\]; valid keys: deadband_rad, feedforward"):
        make_controller("pid", 1, {"kp": 3.0})
    with pytest.raises(ConfigError, match="kp_per_s must be a finite gain >= 0"):
        make_controller("pid", 1, {"kp_per_s": -1.0})


def test_rate_controller_is_open_loop_unless_tracking_is_on() -> None:
    open_loop = make_controller("rate", 1)
    assert open_loop.update(sample(q=0.3, q_ref=0.0, qd_ref=0.2))[0] == pytest.approx(GAIN * 0.2)
    closed = make_controller("rate", 1, {"tracking_gain_per_s": 2.0})
    assert closed.update(sample(q=0.3, q_ref=0.0, qd_ref=0.2))[0] == pytest.approx(GAIN * (0.2 - 0.6))


def test_pid_law_and_saturation() -> None:
    pid = make_controller("pid", 1, {"kp_per_s": 2.0, "ki_per_s2": 0.0, "kd": 0.5})
    assert pid.update(sample(q=0.0, q_ref=0.1, qd=0.2))[0] == pytest.approx(GAIN * (2.0 * 0.1 - 0.5 * 0.2))
    assert pid.update(sample(q=0.0, q_ref=10.0))[0] == 1.0  # clipped to full spool


def test_pid_integral_does_not_wind_up_while_the_valve_is_saturated() -> None:
    pid = make_controller("pid", 1, {"kp_per_s": 100.0, "ki_per_s2": 10.0, "integral_limit_radps": 1.0})
    for _ in range(1000):  # 1 s stuck far from the target at full spool
        pid.update(sample(q=0.0, q_ref=1.0))
    assert pid.integral[0] == 0.0
    small = make_controller("pid", 1, {"kp_per_s": 0.1, "ki_per_s2": 10.0, "integral_limit_radps": 0.2})
    for _ in range(10000):
        small.update(sample(q=0.0, q_ref=0.01))
    assert 10.0 * small.integral[0] == pytest.approx(0.2)  # bounded by integral_limit_radps


def test_deadband_holds_near_a_resting_reference_only_with_hysteresis() -> None:
    ctrl = make_controller("sliding_mode", 1, {"deadband_rad": 0.01})
    assert ctrl.update(sample(q=0.005, q_ref=0.0))[0] == 0.0  # held: the zero-speed spool
    assert ctrl.update(sample(q=0.015, q_ref=0.0))[0] == 0.0  # a count of flicker does not release it ...
    assert ctrl.update(sample(q=0.025, q_ref=0.0))[0] != 0.0  # ... twice the band does
    assert ctrl.update(sample(q=0.015, q_ref=0.0))[0] != 0.0  # and it holds again only inside the band
    assert ctrl.update(sample(q=0.005, q_ref=0.0))[0] == 0.0
    assert ctrl.update(sample(q=0.005, q_ref=0.0, qd_ref=0.1))[0] != 0.0  # a moving reference is followed


def test_state_feedback_scales_the_reference() -> None:
    ctrl = make_controller("state_feedback", 1, {"k_position_per_s": 4.0, "k_velocity": 0.5, "reference_scale": 1.0})
    assert ctrl.update(sample(q=0.1, q_ref=0.2, qd=0.1))[0] == pytest.approx(GAIN * (4.0 * 0.1 - 0.5 * 0.1))


def test_switching_controllers_switch_on_the_sliding_line() -> None:
    smc = make_controller("sliding_mode", 1, {"slope_per_s": 1.0, "gain_inside_per_s": 3.0,
                                              "gain_outside_per_s": -1.0})
    # e = 0.1 > 0, de/dt = -0.5: sigma = 0.1 - 0.5 < 0, so e sigma < 0 -> psi = k2
    assert smc.update(sample(q=0.1, q_ref=0.0, qd=-0.5))[0] == pytest.approx(GAIN * (1.0 * 0.1))
    assert smc.update(sample(q=0.1, q_ref=0.0, qd=0.0))[0] == pytest.approx(GAIN * (-3.0 * 0.1))
    bang = make_controller("bang_bang", 1, {"slope_per_s": 1.0, "drive": 0.8})
    assert bang.update(sample(q=0.1, q_ref=0.0))[0] == -0.8
    assert bang.update(sample(q=0.1, q_ref=0.0, qd=-0.5))[0] == 0.8


# -- the seed's Appendix B.4 findings on the cylinder-driven joint -----------------------------------------
@pytest.fixture(scope="module")
def tuning() -> PidTuning:
    return tune_pid(CONFIG)


def test_quarter_decay_p_gain_overshoots_and_decays(tuning: PidTuning) -> None:
    i = tuning.p_trials.index(tuning.kp_per_s)
    assert 0.15 <= tuning.p_ratios[i] <= 0.35  # successive peaks about a quarter apart
    _, (m,) = step_runs(CONFIG, "pid", {"kp_per_s": tuning.kp_per_s, "kd": 0.0, "feedforward": False}, 10000.0)
    assert m.overshoot > 0.02 and 0 < m.decay_ratio < 1 and abs(m.steady_error_rad) < 1e-3


def test_adding_d_removes_the_overshoot(tuning: PidTuning) -> None:
    assert tuning.kd > 0
    gains = {"kp_per_s": tuning.kp_per_s, "ki_per_s2": tuning.ki_per_s2, "kd": [0.0, tuning.kd],
             "feedforward": False}
    _, (p_only, pd) = step_runs(CONFIG, "pid", gains, 10000.0, 2)
    assert pd.overshoot < 0.02 < p_only.overshoot
    assert pd.tail_rms_rad < 1e-3


def test_the_tuned_pid_at_10hz_oscillates_while_low_gain_p_stays_stable(tuning: PidTuning) -> None:
    gains = {"kp_per_s": [tuning.kp_per_s, 2.0], "ki_per_s2": [tuning.ki_per_s2, 0.0], "kd": [tuning.kd, 0.0],
             "feedforward": False}
    _, (pid, low) = step_runs(CONFIG, "pid", gains, 10.0, 2)
    assert pid.crossings >= 4 and pid.tail_swing_rad > 0.05  # sustained oscillation of several degrees
    assert low.crossings == 0 and low.overshoot < 0.01
    assert abs(low.steady_error_rad) < 0.05


def test_bang_bang_degrades_as_sampling_drops() -> None:
    rms = [step_runs(CONFIG, "bang_bang", {"slope_per_s": 10.0, "drive": 1.0}, hz)[1][0].tail_rms_rad
           for hz in (1000.0, 100.0, 10.0)]
    assert rms[0] < rms[1] < rms[2]

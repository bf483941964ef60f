"""Issue 14's goal table through the default hydraulic controller, tick by tick, and issue 15's invariant: no
command, no motion, and no joint past its URDF speed limit, under every hydraulic controller."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from app.actuation.controllers import CONTROLLERS
from app.core.config import SessionConfig
from app.session.tracking import TwistTracking
from app.tools.bench.hydraulic_tracking import (
    hold,
    hold_settled,
    open_session,
    random_poses,
    rest_drift,
    saturated_cosine,
    single_axis,
    stop_step,
)

LSB = 2 * math.pi / 1024


def _one_command_per_pose(controller: str, poses: int) -> tuple[float, float]:
    """Pooled settled off-axis ratio and ripple of one single-axis command per pose (axis k % 6, alternating sign)."""
    with open_session(controller) as s:
        across = along = 0.0
        ripple = []
        for k, q0 in enumerate(random_poses(s, poses)):
            s.teleport(q0)
            twist = np.zeros(6)
            twist[k % 6] = 0.5 if k % 2 == 0 else -0.5
            got, settled = hold_settled(s, tuple(twist), 1.5, 0.5)
            got = got[settled]
            u = twist / 0.5
            a = got @ u
            across += float(np.linalg.norm(got - a[:, None] * u, axis=1).sum())
            along += float(a.sum())
            ripple.append(np.var(a) / 0.25)
    return across / along, float(np.sqrt(np.mean(ripple)))


def test_the_default_controller_tracks_single_axis_twists_tick_by_tick_at_10_poses() -> None:
    assert SessionConfig().controller == "damped"
    off_axis, ripple = _one_command_per_pose("damped", 10)
    assert off_axis <= 0.03 and ripple <= 0.02, (off_axis, ripple)


def test_the_open_loop_rate_controller_rings_where_the_default_does_not() -> None:
    off_axis, ripple = _one_command_per_pose("rate", 4)
    assert off_axis > 0.03 and ripple > 0.02, (off_axis, ripple)  # the ringing the metrics must catch


def test_a_stop_settles_to_1mm_within_0_3s_and_the_arm_then_holds() -> None:
    with open_session("damped") as s:
        _, settle = stop_step(s, poses=1)
        drift, _ = rest_drift(s)
    assert settle <= 0.3
    assert drift < 0.2e-3


def test_a_saturated_pump_slows_every_joint_alike_and_the_tool_keeps_its_direction(tmp_path: Path) -> None:
    path = tmp_path / "pump.toml"
    path.write_text("[supply]\npump_max_flow_m3ps = 2.5e-4\n")  # 15 L/min: a third of what the move needs
    with open_session("damped", path, max_linear_mps=1.0, max_angular_radps=1.0) as s:
        cosine, least_share, kinds = saturated_cosine(s)
        supply = s.actuator.telemetry()["hydraulics/supply"]
    assert cosine >= 0.999
    assert least_share < 0.6 and kinds.count("pump_saturated") == 1
    assert supply[1] <= 2.5e-4 * 1.001 and supply[3] < 1.0  # pump flow [m^3/s], flow-sharing factor


@pytest.mark.parametrize("controller", CONTROLLERS.names())
def test_no_command_moves_no_joint_and_no_joint_exceeds_its_speed_limit(controller: str) -> None:
    """10 s at rest with the dead-man released: at most 1/6 of an encoder count, so under one count in 60 s
    (the drift is a slow leak, linear in time); then a full-scale step never drives a joint past its limit."""
    with open_session(controller, max_linear_mps=1.0, max_angular_radps=1.5) as s:
        r, q0 = s.robot, s.sim.joint_state().q.copy()
        worst = 0.0
        for _ in range(1000):
            obs = s.tick()
            worst = max(worst, float(np.max(np.abs(obs.qd) / r.velocity_limit)))
        assert np.abs(obs.q - q0).max() <= LSB / 6
        assert worst < 0.01
        for twist in ((1.0, 0, 0, 0, 0, 0), (0, 0, -1.0, 0, 0, 1.0)):
            s.teleport(r.home)
            for _ in range(60):
                hold(s, twist, 0.01)
                worst = max(worst, float(np.max(np.abs(s.sim.joint_state().qd) / r.velocity_limit)))
        assert worst <= 1.0


def test_single_axis_helper_pools_every_axis_and_sign() -> None:
    with open_session("damped") as s:
        res = single_axis(s, poses=1, seconds=0.7, axes=(0,))
    assert len(res.per_command_off_axis) == 2 and res.off_axis <= 0.05


def test_tracking_metrics_separate_a_steady_arm_from_a_ringing_one() -> None:
    t = np.arange(300) * 0.01
    cmd = np.array([0.125, 0.0, 0.0, 0.0, 0.0, 0.0])
    steady, ringing = TwistTracking(0.25, 0.5, 0.01), TwistTracking(0.25, 0.5, 0.01)
    for k, tk in enumerate(t):
        lag = min(1.0, tk / 0.3)  # the same start transient for both
        steady.add(cmd, cmd * lag)
        ring = 0.15 * math.sin(2 * math.pi * 4 * tk)
        ringing.add(cmd, cmd * lag * (1 + ring) + np.array([0, 0.005 * math.sin(2 * math.pi * 4 * tk + k), 0, 0, 0, 0]))
    a, b = steady.summary(), ringing.summary()
    assert a["settled_ticks"] == b["settled_ticks"] == 250
    assert a["settled_off_axis_ratio"] == pytest.approx(0.0, abs=1e-12) and a["speed_ripple"] < 1e-9
    assert b["speed_ripple"] == pytest.approx(0.15 / math.sqrt(2), rel=0.05)
    assert b["settled_off_axis_ratio"] > 0.01
    assert set(a) >= {"mean_cosine", "off_axis_ratio"}  # the old keys stay
    empty = TwistTracking(0.25, 0.5).summary()
    assert empty["settled_off_axis_ratio"] is None and empty["speed_ripple"] is None and empty["mean_cosine"] is None

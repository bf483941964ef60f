"""Output smoothing (``--aids smooth``): jerk-limited joint velocities that never delay a stop and never carry a
joint past its limit margin."""

from __future__ import annotations

import numpy as np

from app.control.smoothing import JerkLimiter
from app.core.aids_config import AidsConfig
from app.core.config import SessionConfig
from app.session.hooks import SessionHook
from app.session.loop import Session
from tests.conftest import ConstantDriver

ACCEL, JERK = 1.0, 8.0  # the defaults [rad/s^2], [rad/s^3]


class Keep(SessionHook):
    def __init__(self) -> None:
        self.qd: list[np.ndarray] = []

    def after_tick(self, ctx) -> None:
        self.qd.append(ctx.safety.qd.copy())


def test_a_step_becomes_a_jerk_limited_ramp_and_a_release_stops_at_once() -> None:
    driver, keep = ConstantDriver(enable=True, twist=(1.0, 0.0, 0.0, 0.0, 0.0, 1.0)), Keep()
    cfg = SessionConfig(actuators="ideal", duration_s=None, aids=AidsConfig(aids="smooth"))
    with Session(cfg, driver=driver, hooks=[keep]) as session:
        for _ in range(150):
            session.tick()
        target = session.aids.smooth_target
        driver.fields["enable"] = False
        session.tick()
    qd, dt = np.array(keep.qd), cfg.loop_dt_s
    accel, jerk = np.diff(qd[:-1], axis=0) / dt, np.diff(qd[:-1], n=2, axis=0) / dt**2
    assert np.abs(accel).max() <= ACCEL * (1 + 1e-6) and np.abs(jerk).max() <= JERK * (1 + 1e-6)
    assert np.abs(accel).max() > 0.5 * ACCEL  # it did ramp at its limits
    assert np.allclose(qd[-2], target, atol=1e-3)  # and arrived at the resolver's velocities
    assert np.array_equal(qd[-1], np.zeros(7))  # the dead-man released: zero in the same tick


def test_smoothing_never_carries_a_joint_past_its_limit_margin() -> None:
    driver = ConstantDriver(enable=True, mode="joint_jog", jog=(1.0, 0, 0, 0, 0, 0, 0))
    cfg = SessionConfig(actuators="ideal", duration_s=None, aids=AidsConfig(aids="smooth", smooth_accel_radps2=0.2))
    with Session(cfg, driver=driver) as session:
        upper = session.robot.upper[0] - session.safety.margin_rad
        start = session.teleport(np.r_[upper - 0.3, np.zeros(6)])
        peak = start.q[0]
        for _ in range(300):
            peak = max(peak, session.tick().q[0])
    assert upper - 0.01 < peak <= upper + 1e-3  # it got to the margin at speed, and no further


def test_a_non_finite_target_stops_and_resets() -> None:
    smoother = JerkLimiter(np.ones(2), 0.01)
    low, high = np.full(2, -10.0), np.full(2, 10.0)
    for _ in range(20):
        moving = smoother.apply(np.array([0.5, -0.5]), low, high)
    assert np.all(np.abs(moving) > 0)
    assert np.array_equal(smoother.apply(np.array([np.nan, 0.0]), low, high), np.zeros(2))
    assert np.array_equal(smoother.qd, np.zeros(2))

"""The teleoperation loop end to end: resolver choice, decoupling, determinism, bad drivers, recording, CLI."""

from __future__ import annotations

import itertools
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from app.control.resolvers import ResolverInput, make_resolver
from app.control.safety import SafetyLayer
from app.core.command import Mode, OperatorCommand
from app.core.config import SessionConfig
from app.core.errors import DriverError
from app.robot.robot_model import RobotModel
from app.session.loop import Session
from tests.conftest import HMM_URDF, ROOT, ConstantDriver


def _problem(model: RobotModel, q: np.ndarray, dx: np.ndarray) -> ResolverInput:
    return ResolverInput(model.jacobian(q), dx, q, model.lower, model.upper, model.velocity_limit, 0.01)


def test_seed_resolver_is_exact_and_picks_the_smallest_peak(rng: np.random.Generator) -> None:
    model = RobotModel(HMM_URDF, "tool")
    resolver = make_resolver("seed")
    checked = 0
    while checked < 50:
        q = model.random_q(rng, margin=0.1)
        jac = model.jacobian(q)
        if np.linalg.svd(jac, compute_uv=False).min() < 0.05:
            continue
        dx = rng.normal(size=6) * 0.1
        result = resolver.solve(_problem(model, q, dx))
        np.testing.assert_allclose(jac @ result.qd, dx, atol=1e-9)
        brute = []  # the method as the dissertation's text describes it, one joint at a time
        for locked in range(7):
            cols = [j for j in range(7) if j != locked]
            sol = np.zeros(7)
            sol[cols] = np.linalg.solve(jac[:, cols], dx)
            brute.append(sol)
        best = int(np.argmin([np.max(np.abs(s)) for s in brute]))
        assert result.candidate == best
        assert result.qd[best] == 0.0
        np.testing.assert_allclose(result.qd, brute[best], atol=1e-12)
        checked += 1


def test_velocity_scaling_is_uniform_and_keeps_the_tool_direction() -> None:
    model = RobotModel(HMM_URDF, "tool")
    q = np.array([0.2, -0.1, 0.3, 0.4, -0.2, 0.3, 0.1])
    dx = np.array([2.0, -1.0, 0.5, 0.0, 1.0, 0.0])  # far beyond the joint speed limits
    raw = make_resolver("seed").solve(_problem(model, q, dx)).qd
    safe = SafetyLayer(model.lower, model.upper, model.velocity_limit).filter(raw, q, 0.01)
    assert safe.limiter == "velocity"
    assert np.max(np.abs(safe.qd) / model.velocity_limit) == pytest.approx(1.0)
    moving = raw != 0  # the seed resolver's locked joint stays at zero
    ratio = safe.qd[moving] / raw[moving]
    np.testing.assert_allclose(ratio, ratio[0])  # one factor for every joint
    achieved = model.jacobian(q) @ safe.qd
    assert achieved @ dx / np.linalg.norm(achieved) / np.linalg.norm(dx) > 1 - 1e-12


def _reachable_poses(model: RobotModel, count: int) -> list[np.ndarray]:
    rng = np.random.default_rng(7)
    poses = []
    while len(poses) < count:
        q = model.random_q(rng, margin=0.35)
        if np.linalg.svd(model.jacobian(q), compute_uv=False).min() > 0.25:
            poses.append(q)
    return poses


@pytest.mark.parametrize("resolver", ["seed", "pinv"])
def test_single_axis_commands_are_decoupled(resolver: str) -> None:
    """Each unit task axis at 10 poses, 0.5 s with ideal actuators: off-axis motion <= 1 % of on-axis."""
    driver = ConstantDriver(enable=True, speed_scale=0.5)
    cfg = SessionConfig(resolver=resolver, actuators="ideal", duration_s=None)
    scale = np.array([cfg.max_linear_mps] * 3 + [cfg.max_angular_radps] * 3)
    worst = 0.0
    with Session(cfg, driver=driver) as session:
        for q0, axis in itertools.product(_reachable_poses(session.robot, 10), range(6)):
            twist = np.zeros(6)
            twist[axis] = 1.0
            driver.fields["twist"] = tuple(twist)
            start = session.teleport(q0)
            for _ in range(50):
                obs = session.tick()
                assert obs.limiter in ("", "velocity")
            moved = np.concatenate([obs.tool_position - start.tool_position,
                                    pin.log3(obs.tool_rotation @ start.tool_rotation.T)]) / scale
            on = moved[axis]
            off = np.linalg.norm(np.delete(moved, axis))
            assert on > 0.05, (q0, axis, moved)
            worst = max(worst, off / on)
    assert worst <= 0.01, worst


def _final_q(seed: int) -> np.ndarray:
    with Session(SessionConfig(actuators="ideal", duration_s=3.0, seed=seed)) as session:
        session.run()
        return session.observation.q


def test_headless_runs_are_deterministic() -> None:
    first, second = _final_q(3), _final_q(3)
    assert np.array_equal(first, second)
    assert np.linalg.norm(first) > 0.01  # the scripted operator moved the arm


class _RaisingDriver(ConstantDriver):
    def poll(self, now_s: float, obs):
        raise RuntimeError("device unplugged")


class _LostDriver(ConstantDriver):
    def poll(self, now_s: float, obs):
        raise DriverError("the device stopped answering: check its cable")


class _WrongShapeDriver(ConstantDriver):
    def poll(self, now_s: float, obs):  # a valid command, but for an arm with three joints
        return OperatorCommand(timestamp_s=now_s, enable=True, mode=Mode.JOINT_JOG, jog=(0.5, 0.5, 0.5))


class _SilentDriver(ConstantDriver):
    def poll(self, now_s: float, obs):
        return None


class _InvalidDriver(ConstantDriver):
    def poll(self, now_s: float, obs):
        return OperatorCommand(timestamp_s=now_s, enable=True, twist=(float("nan"),) * 6)


# per tick: what each bad driver is counted as (a poll that raised also delivered nothing: missing)
@pytest.mark.parametrize(("driver_cls", "counts"), [
    (_RaisingDriver, {"driver_errors": 100, "missing_commands": 100, "rejected_commands": 0}),
    (_LostDriver, {"driver_errors": 100, "missing_commands": 100, "rejected_commands": 0}),
    (_SilentDriver, {"driver_errors": 0, "missing_commands": 100, "rejected_commands": 0}),
    (_InvalidDriver, {"driver_errors": 0, "missing_commands": 100, "rejected_commands": 100}),
    (_WrongShapeDriver, {"driver_errors": 0, "missing_commands": 0, "rejected_commands": 100})])
def test_bad_drivers_leave_the_arm_still_and_the_loop_running(driver_cls: type, counts: dict[str, int]) -> None:
    with Session(SessionConfig(actuators="ideal", duration_s=1.0), driver=driver_cls()) as session:
        q0 = session.observation.q.copy()
        metrics = session.run()
    assert metrics["control_ticks"] == 100
    assert {key: metrics[key] for key in counts} == counts
    assert np.max(np.abs(session.observation.q - q0)) < 1e-3


def test_stale_commands_stop_the_arm() -> None:
    class Frozen(ConstantDriver):
        def poll(self, now_s: float, obs):
            return OperatorCommand(timestamp_s=0.0, enable=True, twist=(1, 0, 0, 0, 0, 0))

    with Session(SessionConfig(actuators="ideal", duration_s=2.0), driver=Frozen()) as session:
        session.run()
        assert np.max(np.abs(session.observation.qd)) < 1e-3  # input from t=0 went stale after 0.25 s


def test_demo_recording_verifies_and_has_one_row_per_tick(tmp_path) -> None:
    from app.recording.read import read_series

    rrd, metrics_file = tmp_path / "demo.rrd", tmp_path / "metrics.json"
    out = subprocess.run([sys.executable, "main.py", "--headless", "--world", "pin_place", "--driver", "scripted",
                          "--record", str(rrd), "--metrics-out", str(metrics_file), "--no-progress"],
                         cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert f"rerun {rrd}" in out.stdout and "task: success True" in out.stdout
    rerun_cli = Path(sys.executable).parent / "rerun"  # the venv's rerun CLI
    cli = str(rerun_cli) if rerun_cli.exists() else "rerun"
    verify = subprocess.run([cli, "rrd", "verify", str(rrd)], capture_output=True, text=True, timeout=120)
    assert verify.returncode == 0, verify.stderr
    import json

    metrics = json.loads(metrics_file.read_text())
    times, q = read_series(rrd, ("/telemetry/joints/q",))["/telemetry/joints/q"]
    assert q.shape == (metrics["control_ticks"], 7) and len(times) > 400 and metrics["end_reason"] == "success"
    assert len(set(times)) == len(times)


def test_cli_errors_list_the_valid_names() -> None:
    for flag, listed in (("--world", "empty"), ("--driver", "scripted"), ("--resolver", "pinv")):
        out = subprocess.run([sys.executable, "main.py", "--headless", flag, "nope"], cwd=ROOT,
                             capture_output=True, text=True, timeout=60)
        assert out.returncode == 2
        assert "choose one of" in out.stderr and listed in out.stderr


def test_interactive_without_display_suggests_headless() -> None:
    env = {k: v for k, v in __import__("os").environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    out = subprocess.run([sys.executable, "main.py"], cwd=ROOT, capture_output=True, text=True, env=env, timeout=60)
    assert out.returncode == 2 and "--headless" in out.stderr

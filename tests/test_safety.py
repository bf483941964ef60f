"""The safety layer under every resolver: limits never crossed, direction kept, singularities, non-finite output."""

from __future__ import annotations

import dataclasses
import logging
import math
from pathlib import Path

import numpy as np
import pytest

from app.control.resolvers import RESOLVERS, Resolver, ResolverInput, ResolverResult, make_resolver
from app.control.safety import SafetyLayer
from app.core.errors import ConfigError
from app.robot.robot_model import RobotModel
from tests.conftest import HMM_URDF, IIWA_URDF, RAIL_URDF
from urdf import generate

DT = 0.01
ARM_FILES = [(HMM_URDF, "tool"), (IIWA_URDF, "lbr_iiwa_link_7"), (RAIL_URDF, "tool")]


@pytest.fixture(scope="module")
def arms() -> list[RobotModel]:
    return [RobotModel(path, link) for path, link in ARM_FILES]


@pytest.fixture(scope="module")
def straight_elbow_arm(tmp_path_factory: pytest.TempPathFactory) -> RobotModel:
    """The project's arm with the elbow's upper limit raised from 85 to 130 deg, so that the straight
    (singular) elbow at 90 deg is reachable; built from urdf/generate.py's table."""
    table = list(generate.ARM)
    elbow, link = table[3]
    assert elbow.name == "elbow"
    table[3] = (dataclasses.replace(elbow, upper=130 * generate.DEG), link)
    path = Path(tmp_path_factory.mktemp("urdf")) / "hmm_arm_straight_elbow.urdf"
    saved = generate.ARM
    generate.ARM = table
    try:
        path.write_text(generate.build(rail=False))
    finally:
        generate.ARM = saved
    return RobotModel(path, "tool")


def layer(model: RobotModel, **kwargs: float) -> SafetyLayer:
    return SafetyLayer(model.lower, model.upper, model.velocity_limit, **kwargs)


def problem(model: RobotModel, q: np.ndarray, dx: np.ndarray) -> ResolverInput:
    return ResolverInput(model.jacobian(q), dx, q, model.lower, model.upper, model.velocity_limit, DT)


@pytest.mark.parametrize("name", RESOLVERS.names())
def test_ten_thousand_random_steps_never_pass_a_limit(arms: list[RobotModel], name: str) -> None:
    """10 000 steps shared by the resolvers (each runs its share on all three arms)."""
    rng = np.random.default_rng(RESOLVERS.names().index(name))
    share = -(-10_000 // len(RESOLVERS.names()))
    steps = 0
    while steps < share:
        model = arms[steps // 30 % len(arms)]
        resolver, safety = make_resolver(name), layer(model)
        q = model.random_q(rng)
        edge = rng.random(model.n) < 0.3  # some joints start at (or inside the margin of) a limit
        q[edge] = np.where(rng.random(model.n) < 0.5, model.lower, model.upper)[edge]
        q = np.clip(q + np.where(edge, rng.uniform(-0.02, 0.02, model.n), 0.0), model.lower, model.upper)
        for _ in range(30):  # a short drive from each start, twists from gentle to far too fast
            dx = rng.normal(size=6) * rng.choice([0.02, 0.3, 5.0])
            result, _ = safety.resolve(resolver, problem(model, q, dx))
            assert np.all(np.isfinite(result.qd))
            assert np.all(np.abs(result.qd) <= model.velocity_limit * (1 + 1e-9))
            q = q + result.qd * DT
            assert np.all(q >= model.lower - 1e-12) and np.all(q <= model.upper + 1e-12)
            steps += 1


@pytest.mark.parametrize("name", [n for n in RESOLVERS.names() if make_resolver(n).exact])
def test_scaling_keeps_the_achieved_twist_parallel_to_the_command(arms: list[RobotModel], name: str) -> None:
    rng = np.random.default_rng(8)
    scaled = 0
    for model in arms:
        resolver, safety = make_resolver(name), layer(model)
        while scaled < 30 * (arms.index(model) + 1):
            q = model.random_q(rng, margin=0.15)
            if np.linalg.svd(model.jacobian(q), compute_uv=False)[-1] < 0.05:
                continue
            dx = rng.normal(size=6) * rng.choice([0.5, 3.0])
            result, _ = safety.resolve(resolver, problem(model, q, dx))
            if not result.limiters or "position" in result.limiters:
                continue
            achieved = model.jacobian(q) @ result.qd
            assert achieved @ dx / (np.linalg.norm(achieved) * np.linalg.norm(dx)) >= 0.9999
            scaled += 1


def test_a_joint_at_its_limit_stops_there_and_the_others_still_serve_the_twist(arms: list[RobotModel]) -> None:
    model = arms[0]
    safety = layer(model)
    q = np.array([0.2, -0.2, 0.1, 0.6, 0.0, 0.2, 0.1])
    q[2] = model.upper[2] - safety.margin_rad - 1e-4  # upper-arm roll right at its boundary
    jac = model.jacobian(q)
    null = np.linalg.svd(jac)[2][6]
    dx = jac @ (0.05 * np.sign(null[2]) * null + np.linalg.pinv(jac) @ np.array([0.05, 0, 0, 0, 0, 0.05]))
    pinv = make_resolver("pinv")
    raw = pinv.solve(problem(model, q, dx)).qd
    assert q[2] + raw[2] * DT > model.upper[2] - safety.margin_rad  # unfiltered, it would enter the margin
    result, _ = safety.resolve(pinv, problem(model, q, dx))
    assert result.limiter == "position"
    assert q[2] + result.qd[2] * DT <= model.upper[2] - safety.margin_rad + 1e-12
    np.testing.assert_allclose(jac @ result.qd, dx, atol=1e-6)  # six other joints still serve all of it
    assert result.severity < 1e-6


def test_joint_commands_stop_at_the_margin_and_scale_uniformly(arms: list[RobotModel]) -> None:
    model = arms[0]
    safety = layer(model)
    q = model.upper - 0.015
    result = safety.filter(np.full(model.n, 0.5), q, DT)
    assert result.limiter == "position"
    np.testing.assert_allclose(q + result.qd * DT, model.upper - safety.margin_rad)
    fast = safety.filter(-3.0 * model.velocity_limit, np.zeros(model.n), DT, model.jacobian(np.zeros(model.n)))
    assert fast.limiter == "velocity" and fast.severity == pytest.approx(2 / 3)
    np.testing.assert_allclose(fast.qd, -model.velocity_limit)
    assert fast.sigma_min > 0 and fast.manipulability > 0
    assert math.isnan(safety.filter(np.zeros(model.n), q, DT).sigma_min)  # no Jacobian, no measure


class _Broken(Resolver):
    """A resolver that has failed (the safety layer must not trust any resolver)."""

    name = "broken"

    def solve(self, problem: ResolverInput) -> ResolverResult:
        qd = np.zeros(problem.q.shape)
        qd[1] = np.nan
        return ResolverResult(qd, 2)


def test_non_finite_output_commands_zero_and_logs_an_event(arms: list[RobotModel],
                                                           caplog: pytest.LogCaptureFixture) -> None:
    model = arms[0]
    safety = layer(model)
    with caplog.at_level(logging.WARNING, logger="app.control.safety"):
        result, _ = safety.resolve(_Broken(), problem(model, model.home, np.full(6, 0.1)))
    assert np.all(result.qd == 0.0) and result.limiter == "nonfinite" and result.severity == 1.0
    assert "broken" in result.event and "zero" in result.event
    assert any("broken" in rec.message for rec in caplog.records)
    jog = safety.filter(np.array([np.inf] + [0.0] * (model.n - 1)), model.home, DT)
    assert np.all(jog.qd == 0.0) and jog.limiter == "nonfinite"


def _drive(model: RobotModel, name: str, twist: np.ndarray, q: np.ndarray, ticks: int) -> dict[str, np.ndarray]:
    resolver, safety = make_resolver(name), layer(model)
    out: dict[str, list] = {"sigma": [], "speed": [], "q": [], "limiter": []}
    for _ in range(ticks):
        result, _ = safety.resolve(resolver, problem(model, q, twist))
        out["speed"].append(np.linalg.norm(model.jacobian(q) @ result.qd))
        out["limiter"].append(result.limiter)
        q = q + result.qd * DT
        out["q"].append(q)
        out["sigma"].append(np.linalg.svd(model.jacobian(q), compute_uv=False)[-1])
    return {k: np.array(v) for k, v in out.items()}


@pytest.mark.parametrize("name", ["seed", "pinv", "dls", "wln"])
def test_driving_into_the_elbow_singularity_slows_stops_before_it_and_backs_out(straight_elbow_arm: RobotModel,
                                                                                name: str) -> None:
    model = straight_elbow_arm
    safety = layer(model)
    q = np.zeros(model.n)
    q[3] = math.radians(60)
    up = np.array([0.0, 0.0, 0.1, 0.0, 0.0, 0.0])  # straight up: stretches the arm toward the straight elbow
    forward = _drive(model, name, up, q, 500)
    assert forward["sigma"].min() >= safety.sigma_stop * (1 - 1e-3)  # never reaches the hard threshold
    assert np.degrees(forward["q"][:, 3]).max() < 90.0
    slow = np.flatnonzero(forward["sigma"] < safety.sigma_slow)
    assert slow.size and "singularity" in forward["limiter"][slow[0]:]
    assert forward["speed"][0] == pytest.approx(np.linalg.norm(up))  # full speed far from it
    assert forward["speed"][-20:].max() < 0.1 * np.linalg.norm(up)  # slowed to (almost) a stop before it
    back = _drive(model, name, -up, forward["q"][-1], 150)
    assert "singularity" not in back["limiter"][:20]  # moving away is not held back (joint speed limits it)
    assert np.all(np.diff(back["sigma"][:20]) > 0) and back["speed"].min() > 0.01 * np.linalg.norm(up)
    if make_resolver(name).exact:  # damped least squares trades tracking for smoothness and drifts sideways
        assert back["sigma"][-1] > safety.sigma_slow
        assert back["speed"][-10:].min() == pytest.approx(np.linalg.norm(up))  # out of it, full speed again


def test_from_inside_the_stop_zone_only_motion_away_is_allowed(straight_elbow_arm: RobotModel) -> None:
    model = straight_elbow_arm
    safety = layer(model)
    q = np.zeros(model.n)
    q[3] = math.radians(89.6)  # sigma_min ~ 0.004 < sigma_stop
    assert np.linalg.svd(model.jacobian(q), compute_uv=False)[-1] < safety.sigma_stop
    pinv = make_resolver("pinv")
    bend = np.zeros(model.n)
    bend[3] = -0.3  # bend the elbow: away from the singularity
    away_twist = model.jacobian(q) @ bend
    result, _ = safety.resolve(pinv, problem(model, q, away_twist))
    assert result.limiter != "singularity"
    np.testing.assert_allclose(model.jacobian(q) @ result.qd, away_twist, atol=1e-9)
    toward, _ = safety.resolve(pinv, problem(model, q, -away_twist))
    assert toward.limiter == "singularity" and toward.severity == 1.0 and np.all(toward.qd == 0.0)


def test_construction_checks_shapes_and_thresholds(arms: list[RobotModel]) -> None:
    model = arms[0]
    with pytest.raises(ConfigError):
        SafetyLayer(model.lower, model.upper[:3], model.velocity_limit)
    with pytest.raises(ConfigError):
        SafetyLayer(model.upper, model.lower, model.velocity_limit)
    with pytest.raises(ConfigError):
        layer(model, margin_rad=2.0)
    with pytest.raises(ConfigError):
        layer(model, sigma_slow=0.01, sigma_stop=0.02)

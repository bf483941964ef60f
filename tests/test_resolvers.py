"""Redundancy resolvers: exactness, the seed method against the dissertation's text, criteria, baselines."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from app.control.resolvers import RESOLVERS, ResolverInput, make_resolver
from app.control.resolvers.criteria import CRITERIA, SelectionCriterion, Weighted, make_criterion
from app.control.resolvers.dls import DampedLeastSquaresResolver
from app.control.resolvers.kinematics import hessian, manipulability, manipulability_gradient
from app.control.resolvers.seed import SeedResolver
from app.core.errors import ConfigError, UnknownNameError
from app.robot.robot_model import RobotModel
from tests.conftest import HMM_URDF, IIWA_URDF, RAIL_URDF

ARM_FILES = {"hmm_arm": (HMM_URDF, "tool"), "iiwa": (IIWA_URDF, "lbr_iiwa_link_7"), "hmm_arm_rail": (RAIL_URDF, "tool")}
DT = 0.01


@pytest.fixture(scope="module")
def arms() -> dict[str, RobotModel]:
    return {name: RobotModel(path, link) for name, (path, link) in ARM_FILES.items()}


def problem(model: RobotModel, q: np.ndarray, dx: np.ndarray, jac: np.ndarray | None = None) -> ResolverInput:
    jac = model.jacobian(q) if jac is None else jac
    return ResolverInput(jac, dx, q, model.lower, model.upper, model.velocity_limit, DT)


def well_conditioned(model: RobotModel, rng: np.random.Generator, count: int, sigma: float = 0.1):
    """``count`` (q, J) pairs with sigma_min(J) >= ``sigma``, at least 0.1 rad inside every limit."""
    found = []
    while len(found) < count:
        q = model.random_q(rng, margin=0.1)
        jac = model.jacobian(q)
        if np.linalg.svd(jac, compute_uv=False)[-1] >= sigma:
            found.append((q, jac))
    return found


def brute_candidates(jac: np.ndarray, dx: np.ndarray) -> list[tuple[tuple[int, ...], np.ndarray, float]]:
    """The dissertation's method spelled out: lock each n-subset, solve the square rest one at a time."""
    j = jac.shape[1]
    out = []
    for locked in itertools.combinations(range(j), j - 6):
        cols = [i for i in range(j) if i not in locked]
        square = jac[:, cols]
        hadamard = abs(np.linalg.det(square)) / np.prod(np.linalg.norm(square, axis=0))
        sol = np.zeros(j)
        sol[cols] = np.linalg.solve(square, dx)
        out.append((locked, sol, hadamard))
    return out


def test_registry_lists_every_method_and_rejects_unknown_names() -> None:
    expected = {"seed", "seed-norm", "seed-limits", "seed-manip", "seed-mix", "pinv", "wpinv", "dls", "wln",
                "nullspace-limits", "nullspace-manip"}
    assert set(RESOLVERS.names()) == expected
    for name in expected:
        assert make_resolver(name).name == name
    with pytest.raises(UnknownNameError, match="seed-mix"):
        make_resolver("pseudo")


@pytest.mark.parametrize("name", [n for n in RESOLVERS.names() if n != "dls"])
@pytest.mark.parametrize("arm", list(ARM_FILES))
def test_exact_resolvers_satisfy_the_twist(arms: dict[str, RobotModel], arm: str, name: str) -> None:
    model, resolver = arms[arm], make_resolver(name)
    assert resolver.exact
    rng = np.random.default_rng(7)
    for q, jac in well_conditioned(model, rng, 40):
        dx = rng.normal(size=6) * 0.2
        qd = resolver.solve(problem(model, q, dx, jac)).qd
        np.testing.assert_allclose(jac @ qd, dx, atol=1e-9)


def test_dls_is_exact_away_from_singularities_and_its_error_is_bounded_and_shrinks_with_damping(
        arms: dict[str, RobotModel]) -> None:
    model = arms["hmm_arm"]
    rng = np.random.default_rng(3)
    dls = make_resolver("dls")
    assert not dls.exact
    for q, jac in well_conditioned(model, rng, 20, sigma=0.06):
        dx = rng.normal(size=6)
        np.testing.assert_allclose(jac @ dls.solve(problem(model, q, dx, jac)).qd, dx, atol=1e-9)
    near = 0
    while near < 20:  # configurations with sigma_min below epsilon = 0.05, where damping acts
        q = model.random_q(rng)
        jac = model.jacobian(q)
        if np.linalg.svd(jac, compute_uv=False)[-1] >= 0.04:
            continue
        near += 1
        dx = rng.normal(size=6)
        errors = [np.linalg.norm(jac @ DampedLeastSquaresResolver(lambda_max=lam).solve(problem(model, q, dx, jac)).qd
                                 - dx) for lam in (0.2, 0.1, 0.05, 0.02, 0.0)]
        assert all(e <= np.linalg.norm(dx) + 1e-12 for e in errors)  # never worse than not moving
        assert all(a >= b - 1e-12 for a, b in itertools.pairwise(errors))  # less damping, smaller error
        assert errors[0] > errors[-2] and errors[-1] < 1e-8


@pytest.mark.parametrize("arm", ["hmm_arm", "iiwa"])
def test_seed_reproduces_the_dissertations_method_for_one_redundant_joint(arms: dict[str, RobotModel],
                                                                         arm: str) -> None:
    model, seed = arms[arm], make_resolver("seed")
    rng = np.random.default_rng(11)
    for q, jac in well_conditioned(model, rng, 60, sigma=0.05):
        dx = rng.normal(size=6) * 0.1
        result = seed.solve(problem(model, q, dx, jac))
        brute = [(lk, sol) for lk, sol, h in brute_candidates(jac, dx) if h >= 1e-4]
        locked, best = min(brute, key=lambda c: np.max(np.abs(c[1])))
        assert result.candidate == locked[0]  # the locked joint's index (what the loop records)
        assert result.info["locked_0"] == locked[0]
        assert result.qd[locked[0]] == 0.0
        np.testing.assert_allclose(result.qd, best, atol=1e-10)


def test_seed_handles_two_redundant_joints_on_the_rail(arms: dict[str, RobotModel]) -> None:
    model, seed = arms["hmm_arm_rail"], make_resolver("seed")
    rng = np.random.default_rng(5)
    combos = list(itertools.combinations(range(8), 2))
    assert len(combos) == 28
    for q, jac in well_conditioned(model, rng, 40):
        dx = rng.normal(size=6) * 0.1
        result = seed.solve(problem(model, q, dx, jac))
        brute = [(lk, sol) for lk, sol, h in brute_candidates(jac, dx) if h >= 1e-4]
        locked, best = min(brute, key=lambda c: np.max(np.abs(c[1])))
        assert combos[result.candidate] == locked
        assert (result.info["locked_0"], result.info["locked_1"]) == locked
        assert np.all(result.qd[list(locked)] == 0.0)
        np.testing.assert_allclose(result.qd, best, atol=1e-10)


def test_seed_with_no_redundancy_is_the_plain_solve(rng: np.random.Generator) -> None:
    seed = SeedResolver()
    for _ in range(20):
        jac = rng.normal(size=(6, 6))
        dx = rng.normal(size=6)
        q = np.zeros(6)
        result = seed.solve(ResolverInput(jac, dx, q, q - 1, q + 1, np.ones(6), DT))
        np.testing.assert_allclose(result.qd, np.linalg.solve(jac, dx), atol=1e-10)
        assert result.candidate == -1 and result.info["candidates"] == 1.0


def test_seed_skips_singular_candidates_and_falls_back_when_all_are(arms: dict[str, RobotModel]) -> None:
    model, seed = arms["iiwa"], make_resolver("seed")
    rng = np.random.default_rng(2)
    for q, jac in well_conditioned(model, rng, 30, sigma=0.05):
        # Locking the iiwa's elbow leaves two spherical joints: that candidate is always singular.
        result = seed.solve(problem(model, q, rng.normal(size=6) * 0.1, jac))
        assert result.candidate != 3 and result.info["candidates"] <= 6
    singular = seed.solve(problem(model, np.zeros(7), np.array([0.1, 0, 0, 0, 0, 0.1])))  # stretched upright
    assert singular.candidate == -1 and singular.info["fallback"] == 1.0
    assert np.all(np.isfinite(singular.qd))


@pytest.mark.parametrize("criterion", ["norm", "limits", "manipulability", "weighted"])
def test_each_criterion_picks_the_candidate_it_scores_best(arms: dict[str, RobotModel], criterion: str) -> None:
    model = arms["hmm_arm"]
    seed, score = SeedResolver(criterion), make_criterion(criterion)
    rng = np.random.default_rng(13)
    for q, jac in well_conditioned(model, rng, 30):
        p = problem(model, q, rng.normal(size=6) * 0.2, jac)
        sols = np.array([sol for _, sol, h in brute_candidates(jac, p.twist) if h >= 1e-4])
        result = seed.solve(p)
        costs = score.cost(p, sols)
        assert score.cost(p, result.qd[None, :])[0] <= costs.min() + 1e-9 * max(1.0, abs(costs.min()))


def test_weighted_criterion_validates_its_weights() -> None:
    with pytest.raises(ConfigError):
        Weighted({"max_abs": -1.0})
    with pytest.raises(ConfigError):
        Weighted({"max_abs": 0.0})
    with pytest.raises(ConfigError, match="max_abs"):
        Weighted({"weighted": 1.0})
    with pytest.raises(UnknownNameError, match="manipulability"):
        Weighted({"speed": 1.0})
    assert set(CRITERIA.names()) == {"max_abs", "norm", "limits", "manipulability", "weighted"}


def test_a_new_criterion_is_a_small_class(arms: dict[str, RobotModel]) -> None:
    class PreferLockingTheBase(SelectionCriterion):  # the README example
        name = "lock_base"

        def cost(self, problem: ResolverInput, candidates: np.ndarray) -> np.ndarray:
            return np.abs(candidates[:, 0])  # zero only for the candidate that locks joint 0

    model = arms["hmm_arm"]
    q, jac = well_conditioned(model, np.random.default_rng(1), 1)[0]
    result = SeedResolver(PreferLockingTheBase()).solve(problem(model, q, np.full(6, 0.1), jac))
    assert result.candidate == 0 and result.qd[0] == 0.0


def test_weighted_pinv_minimises_speed_as_a_share_of_each_limit(arms: dict[str, RobotModel]) -> None:
    model = arms["hmm_arm_rail"]
    rng = np.random.default_rng(4)
    for q, jac in well_conditioned(model, rng, 10):
        dx = rng.normal(size=6) * 0.1
        qd = make_resolver("wpinv").solve(problem(model, q, dx, jac)).qd
        null = np.linalg.svd(jac)[2][6:]  # (2, 8) null-space basis
        # optimal for sum (qd_i / limit_i)^2 over J qd = dx: the W-gradient is orthogonal to the null space
        np.testing.assert_allclose(null @ (qd / model.velocity_limit**2), 0.0, atol=1e-9)


def test_wln_holds_back_a_joint_moving_toward_its_limit(arms: dict[str, RobotModel]) -> None:
    model = arms["hmm_arm"]
    q = np.array([0.2, -0.2, 0.1, 0.6, 0.0, 0.2, 0.1])
    q[2] = model.upper[2] - 0.03  # upper-arm roll next to its limit
    jac = model.jacobian(q)
    null = np.linalg.svd(jac)[2][6]
    pinv = make_resolver("pinv").solve(problem(model, q, np.zeros(6), jac)).qd
    dx = jac @ (pinv + 0.3 * np.sign(null[2]) * null)  # a twist the pinv solves by driving joint 2 up
    toward = make_resolver("pinv").solve(problem(model, q, dx, jac)).qd
    assert toward[2] > 0
    wln = make_resolver("wln")
    held = wln.solve(problem(model, q, dx, jac)).qd
    assert 0 <= held[2] < 0.2 * toward[2]
    np.testing.assert_allclose(jac @ held, dx, atol=1e-9)
    away = wln.solve(problem(model, q, -dx, jac))  # moving away: unweighted, i.e. the pseudo-inverse
    np.testing.assert_allclose(away.qd, -toward, atol=1e-9)


@pytest.mark.parametrize("name", ["nullspace-limits", "nullspace-manip"])
def test_nullspace_gradient_improves_its_objective_without_moving_the_tool(arms: dict[str, RobotModel],
                                                                          name: str) -> None:
    model = arms["hmm_arm"]
    resolver = make_resolver(name)
    mid, half = 0.5 * (model.upper + model.lower), 0.5 * (model.upper - model.lower)

    def objective(q: np.ndarray) -> float:  # what each one climbs: Liegeois's H, or ln w
        if name == "nullspace-limits":
            return -float(np.sum(((q - mid) / half) ** 2))
        return float(np.log(manipulability(model.jacobian(q))))

    q = np.array([0.9, 0.1, -0.9, 0.5, 0.2, 0.1, 0.1])  # shoulder yaw and upper-arm roll near opposite limits
    start, values = model.fk(q).position, [objective(q)]
    for _ in range(200):
        jac = model.jacobian(q)
        qd = resolver.solve(problem(model, q, np.zeros(6), jac)).qd
        np.testing.assert_allclose(jac @ qd, 0.0, atol=1e-12)
        q = q + qd * DT
        values.append(objective(q))
    assert np.linalg.norm(model.fk(q).position - start) < 2e-3  # first-order drift only
    assert all(b > a - 1e-9 for a, b in itertools.pairwise(values)) and values[-1] > values[0] + 1e-3


@pytest.mark.parametrize("arm", list(ARM_FILES))
def test_kinematic_hessian_from_the_jacobian_alone_matches_finite_differences(arms: dict[str, RobotModel],
                                                                             arm: str) -> None:
    model = arms[arm]
    q = model.random_q(np.random.default_rng(9), margin=0.2)
    eps = 1e-6
    steps = np.eye(model.n) * eps
    numeric = np.stack([(model.jacobian(q + s) - model.jacobian(q - s)) / (2 * eps) for s in steps], axis=2)
    np.testing.assert_allclose(hessian(model.jacobian(q)), numeric, atol=1e-7)
    w, grad = manipulability_gradient(model.jacobian(q))
    numeric_grad = [(manipulability(model.jacobian(q + s)) - manipulability(model.jacobian(q - s))) / (2 * eps)
                    for s in steps]
    assert w == pytest.approx(manipulability(model.jacobian(q)))
    np.testing.assert_allclose(grad, numeric_grad, atol=1e-6)


def test_constructor_validation() -> None:
    with pytest.raises(ConfigError):
        SeedResolver(min_hadamard=0.0)
    with pytest.raises(UnknownNameError, match="max_abs"):
        SeedResolver("fastest")
    with pytest.raises(ConfigError):
        DampedLeastSquaresResolver(epsilon=0.0)
    with pytest.raises(ConfigError, match="joints"):
        make_resolver("seed").solve(ResolverInput(np.ones((6, 5)), np.zeros(6), np.zeros(5), -np.ones(5),
                                                  np.ones(5), np.ones(5), DT))


def test_benchmark_writes_the_documented_json_and_plots(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    from app.tools.bench import run_bench

    out = tmp_path / "resolvers.json"
    assert run_bench("resolvers", ["--resolvers", "seed,dls", "--arms", "hmm_arm_rail", "--random", "3",
                                   "--time-scale", "0.1", "--json", str(out), "--plots", str(tmp_path / "plots")]) == 0
    rows = json.loads(out.read_text())
    keys = {"resolver", "arm", "redundant_joints", "pos_err_mm_mean", "pos_err_mm_max", "rot_err_deg_mean",
            "rot_err_deg_max", "qd_ratio_peak", "qd_ratio_rms", "limit_violations", "near_singular_s",
            "speed_fraction", "solve_us_median", "solve_us_p99", "solve_vs_pinv"}
    assert [(r["resolver"], r["arm"], r["redundant_joints"]) for r in rows] == [("seed", "hmm_arm_rail", 2),
                                                                                 ("dls", "hmm_arm_rail", 2)]
    for row in rows:
        assert set(row) == keys
        assert row["limit_violations"] == 0 and row["qd_ratio_peak"] <= 1.0 + 1e-9
        assert 0.5 < row["speed_fraction"] <= 1.1 and row["solve_vs_pinv"] > 0
    assert sorted(p.name for p in (tmp_path / "plots").iterdir()) == [
        "hmm_arm_rail_elbow-stretch.png", "hmm_arm_rail_shoulder-align.png", "hmm_arm_rail_wrist-pitch.png"]
    assert "| seed | hmm_arm_rail | 2 |" in capsys.readouterr().out
    with pytest.raises(UnknownNameError, match="iiwa"):
        run_bench("resolvers", ["--arms", "puma"])

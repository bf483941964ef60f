"""Hydraulic models, couplings and config: the seed's Appendix A/B findings as assertions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from app.actuation.hydraulics import (
    MODELS,
    Drives,
    Transmission,
    drive_spec,
    joint_range,
    lever_arm,
    linkage_angle,
    linkage_stroke,
    load_config,
)
from app.actuation.hydraulics.models import smooth_sqrt
from app.actuation.hydraulics.params import _merge
from app.core.errors import ConfigError, UnknownNameError
from app.tools.bench.hydraulic_rig import GRAVITY_MPS2, JointRig, bench_spec, lifted_mass, mass_on_link

CONFIG = load_config()
DT = CONFIG["bench"]["dt_s"]
LOADS = np.array([100.0, 500.0, 1000.0, 2000.0, 3000.0])


@pytest.fixture(scope="module")
def b1_runs() -> dict[str, object]:
    """B.1: the step-spool lift of 100-3000 kg by every model over 2 s."""
    spec = bench_spec(CONFIG, "b1")
    return {m: JointRig(spec, m, len(LOADS), LOADS, lifted_mass(LOADS)).run(0.0, 2.0, DT, spool=1.0)
            for m in MODELS.names()}


def test_static_capacity_is_the_seeds_2142_kg() -> None:
    spec = bench_spec(CONFIG, "b1")
    capacity = spec.supply_pressure_pa * spec.displacement / GRAVITY_MPS2
    assert capacity == pytest.approx(2142.0, abs=2.0)  # the seed used g = 9.8


def test_simple_model_stroke_is_the_same_at_every_load(b1_runs: dict) -> None:
    x = b1_runs["simple"].x[-1]
    assert np.ptp(x) < 1e-9 and x[0] > 0.3


def test_pressure_model_accelerates_without_terminal_speed(b1_runs: dict) -> None:
    trace = b1_runs["pressure"]
    half = len(trace.t_s) // 2
    v_1s, v_2s = trace.v[half], trace.v[-1]
    assert np.all(np.abs(v_2s) > 1.9 * np.abs(v_1s))  # speed grows linearly: constant acceleration
    assert np.all(np.abs(v_2s) > 1.0)


def test_full_model_agrees_at_light_load_is_sluggish_at_2000_and_backward_at_3000(b1_runs: dict) -> None:
    simple, full = b1_runs["simple"].x[-1], b1_runs["full"].x[-1]
    assert full[0] == pytest.approx(simple[0], rel=0.03)  # 100 kg
    assert full[1] == pytest.approx(simple[1], rel=0.15)  # 500 kg
    assert np.all(np.diff(full) < 0)  # heavier is slower
    assert 0.0 < full[3] < 0.35 * simple[3]  # 2000 kg: still up, sluggish
    assert full[4] < -0.05  # 3000 kg: beyond the 2142 kg capacity, pushed back against the valve
    v = b1_runs["full"].v
    assert v[-1] == pytest.approx(v[len(v) // 2], rel=0.05)  # a terminal speed at every load


def test_full_model_energy_does_not_grow_with_the_valve_closed() -> None:
    """Valve closed, no leakage, no damping: mechanical + oil energy stays bounded over 10 s."""
    cfg = _merge(CONFIG, {"bench": {"b1": {"leakage_m3_per_s_pa": 0.0, "damping": 0.0}}})
    spec = bench_spec(cfg, "b1")
    mass = 1000.0
    trace = JointRig(spec, "full", 1, mass, lifted_mass(np.array([mass]))).run(0.0, 10.0, DT, spool=0.0,
                                                                                  qd0=0.2, samples=20000)
    energy = (0.5 * mass * trace.qd[:, 0] ** 2 + mass * GRAVITY_MPS2 * trace.q[:, 0]
              + spec.total_volume_m3 * trace.pressure_pa[:, 0] ** 2 / (8.0 * spec.bulk_modulus_pa))
    first, last = energy[trace.t_s < 1.0], energy[trace.t_s > 9.0]
    assert np.ptp(trace.q[:, 0]) > 1e-4  # it does oscillate on the oil column
    assert last.max() <= first.max() * (1 + 1e-3) + 1e-6


def test_halving_the_step_changes_the_stroke_at_1s_by_under_1_percent() -> None:
    spec = bench_spec(CONFIG, "b1")
    strokes = []
    for dt in (DT, DT / 2):
        rig = JointRig(spec, "full", 1, 1000.0, lifted_mass(np.array([1000.0])))
        strokes.append(rig.run(0.0, 1.0, dt, spool=1.0).x[-1, 0])
    assert abs(strokes[1] - strokes[0]) < 0.01 * abs(strokes[1])


def test_closed_valve_pressure_is_stable_at_the_physics_step_explicit_euler_is_not() -> None:
    """The linearly implicit update holds a stiff oil column at 1 ms; explicit Euler would blow up."""
    spec = drive_spec("j", {"drive": "linear_cylinder", "area_m2": 1e-3, "stroke_m": 0.01, "area_gradient_m": 1e-3,
                            "line_volume_m3": 0.0, "leakage_m3_per_s_pa": 1e-9}, CONFIG)
    model = MODELS.get("full")(Drives([spec], "full", np.array([0.0]), np.array([0.01])).arrays)
    model.reset(np.array([1e7]))
    rate = 4 * spec.bulk_modulus_pa / spec.total_volume_m3 * spec.leakage_m3_per_s_pa  # leak decay [1/s]
    assert rate * 1e-3 > 2.0  # explicit Euler's stability limit is dt < 2 / rate
    for _ in range(100):
        model.step(np.zeros(1), 1e-3)
    assert 0.0 <= model.pressure[0] < 1e7


def test_smooth_root_is_finite_at_zero_and_exact_away_from_it() -> None:
    u = np.array([-0.5, -1e-9, 0.0, 1e-9, 0.25, 1.0])
    root, scale = smooth_sqrt(u)
    assert root[2] == 0.0 and np.all(np.isfinite(scale))
    assert root[[0, 4, 5]] == pytest.approx(np.sign(u[[0, 4, 5]]) * np.sqrt(np.abs(u[[0, 4, 5]])), rel=1e-4)


def test_full_model_inverse_gives_the_requested_speed_against_a_load() -> None:
    spec = bench_spec(CONFIG, "b1")
    model = MODELS.get("full")(Drives([spec] * 2, "full", np.zeros(2), np.ones(2)).arrays)
    load = np.array([0.6, 0.6]) * spec.supply_pressure_pa
    spool = model.spool_for(np.array([0.05, -0.05]), load)
    model.reset(load)
    model.set_spool(spool)
    model.step(np.array([0.05, -0.05]), 1e-4)
    assert model.pressure == pytest.approx(load, rel=1e-3)  # the flow matches the motion: pressure holds
    assert abs(spool[0]) > abs(spool[1])  # lifting against the load needs more opening than lowering


def test_cosine_rule_linkage_round_trips_and_its_lever_arm_is_the_stroke_derivative() -> None:
    a, b, d = 0.2, 0.4, 0.3
    theta = np.linspace(0.9, 3.0, 9)
    x = linkage_stroke(theta, a, b, d)
    assert (x + d) ** 2 == pytest.approx(a * a + b * b - 2 * a * b * np.cos(theta))
    assert linkage_angle(x, a, b, d) == pytest.approx(theta)
    h = 1e-6
    numeric = (linkage_stroke(theta + h, a, b, d) - linkage_stroke(theta - h, a, b, d)) / (2 * h)
    assert lever_arm(theta, a, b, d) == pytest.approx(numeric, rel=1e-6)


def test_seed_linkage_end_stops_span_its_stroke() -> None:
    spec = bench_spec(CONFIG, "b2")
    low, high = joint_range(spec.linkage, spec.stroke_m)
    assert low == pytest.approx(math.acos((0.2 - 0.09) / 0.16))  # x = 0
    assert high == pytest.approx(math.pi)  # x = 0.3: the rod lines up with the links


def test_cylinder_joint_reaches_its_end_stop_and_holds() -> None:
    spec = bench_spec(CONFIG, "b2")
    mass, link = CONFIG["bench"]["b2"]["mass_kg"], spec.linkage.b_m
    rig = JointRig(spec, "full", 1, mass * link * link, mass_on_link(mass, link))
    trace = rig.run(rig.stops[0], 3.0, DT, spool=0.75)
    assert trace.x[-1, 0] == pytest.approx(spec.stroke_m)
    assert trace.qd[-1, 0] == 0.0
    assert trace.pressure_pa[-1, 0] == pytest.approx(spec.supply_pressure_pa, rel=0.01)  # dead-headed
    stroke_speed = trace.v[(trace.t_s > 0.3) & (trace.t_s < 1.5), 0]
    assert np.ptp(stroke_speed) < 0.1 * stroke_speed.mean()  # stroke ~linear while the angle is not


def test_motor_joint_is_linear_in_the_gear_ratio() -> None:
    spec = bench_spec(CONFIG, "b3")
    case = CONFIG["bench"]["b3"]
    rig = JointRig(spec, "full", 1, case["inertia_kg_m2"], lambda q: np.zeros_like(q), case["friction_n_m"])
    trace = rig.run(0.0, 2.0, DT, spool=case["spool"])
    assert trace.x[:, 0] == pytest.approx(4.0 * trace.q[:, 0])
    assert trace.qd[-1, 0] > 0.1


def test_transmission_rejects_a_stroke_that_does_not_cover_the_joint() -> None:
    table = dict(CONFIG["bench"]["b2"])
    table = {k: v for k, v in table.items() if k not in ("mass_kg", "spool", "duration_s")}
    spec = drive_spec("elbow", table, _merge(CONFIG, {"supply": {"pressure_pa": 1e7}}))
    with pytest.raises(ConfigError, match="end stops"):
        Transmission([spec], np.array([0.0]), np.array([2.0]))


def test_config_errors_name_the_table_and_the_fix(tmp_path: object) -> None:
    with pytest.raises(ConfigError, match=r"\[joints.elbow\] drive must be one of motor, cylinder"):
        drive_spec("elbow", {"drive": "piston"}, CONFIG)
    with pytest.raises(ConfigError, match="unknown keys"):
        drive_spec("elbow", {"drive": "motor", "gear": 3}, CONFIG)
    with pytest.raises(ConfigError, match="needs 'displacement_m3_per_rad'"):
        drive_spec("elbow", {"drive": "motor", "gear_ratio": 3.0}, CONFIG)
    with pytest.raises(ConfigError, match="does not exist"):
        load_config(tmp_path / "missing.toml")  # type: ignore[operator]
    with pytest.raises(UnknownNameError, match="full, pressure, simple"):
        MODELS.get("merritt")


def test_user_config_merges_over_the_defaults(tmp_path: object) -> None:
    path = tmp_path / "h.toml"  # type: ignore[operator]
    path.write_text("[supply]\npressure_pa = 1.6e7\n[joints.elbow]\ngear_ratio = 30.0\n")
    cfg = load_config(path)
    assert cfg["supply"]["pressure_pa"] == 1.6e7 and cfg["supply"]["relief_ratio"] == 1.15
    assert cfg["joints"]["elbow"]["gear_ratio"] == 30.0 and "displacement_m3_per_rad" in cfg["joints"]["elbow"]

"""Study plans: counterbalancing (balanced Latin squares), each participant's trial list, plan validation, and
the worked example reproducing the dissertation's design."""

from __future__ import annotations

import itertools
from collections import Counter
from pathlib import Path

import pytest

from app.core.errors import ConfigError
from app.tools.study.plan import load_plan, plan_from_dict
from app.tools.study.schedule import balanced_latin_square, condition_order, design, schedule
from app.tools.study.virtual import SkillProfile

EXAMPLE = Path(__file__).resolve().parent.parent / "docs" / "examples" / "dissertation-study.toml"


def _adjacent_pairs(rows: list[list[int]]) -> Counter:
    return Counter((a, b) for row in rows for a, b in itertools.pairwise(row))


def _is_latin(rows: list[list[int]], n: int) -> bool:
    return (all(sorted(r) == list(range(n)) for r in rows)
            and all(sorted(col) == list(range(n)) for col in zip(*rows, strict=True)))


@pytest.mark.parametrize("n", [2, 4, 6, 8, 10])
def test_even_square_is_latin_and_balances_first_order_carry_over(n: int) -> None:
    rows = balanced_latin_square(n)
    assert len(rows) == n and _is_latin(rows, n)  # each condition in each position once
    pairs = _adjacent_pairs(rows)
    assert set(pairs) == {(a, b) for a in range(n) for b in range(n) if a != b}
    assert set(pairs.values()) == {1}  # every condition directly follows every other exactly once


@pytest.mark.parametrize("n", [3, 5, 7, 9])
def test_odd_count_uses_two_squares_balanced_together(n: int) -> None:
    rows = balanced_latin_square(n)
    assert len(rows) == 2 * n
    assert _is_latin(rows[:n], n) and _is_latin(rows[n:], n)  # each block is a Latin square
    pairs = _adjacent_pairs(rows)
    assert set(pairs) == {(a, b) for a in range(n) for b in range(n) if a != b}
    assert set(pairs.values()) == {2}  # every ordered pair adjacent twice over the two blocks
    assert set(_adjacent_pairs(rows[:n]).values()) != {1}  # one square alone cannot balance odd n


def _plan(**study: object) -> dict:
    return {"study": {"seed": 5, **study},
            "interfaces": [{"name": "master", "driver": "master_arm"}, {"name": "pad", "driver": "gamepad"},
                           {"name": "phone", "driver": "phone"}],
            "tasks": [{"name": "pin", "world": "pin_place"}, {"name": "chain", "world": "hoist_chain"}],
            "participants": [{"id": f"P{i}"} for i in range(1, 7)]}


def test_schedule_walks_the_participants_row_with_practice_and_repetitions() -> None:
    plan = plan_from_dict(_plan(practice=1, repetitions=2))
    rnd = plan.rounds[0]
    square = balanced_latin_square(6)
    conds = plan.conditions()
    for k, pid in enumerate(plan.round_participants(rnd)):
        trials = schedule(plan, rnd, pid)
        measured = [t.condition for t in trials if not t.practice]
        assert measured == [conds[i] for i in square[k]] * 2
        practice = [i for i, t in enumerate(trials) if t.practice]
        assert len(practice) == 3  # one per interface, before its first measured trial, on that trial's task
        for i in practice:
            nxt = trials[i + 1]
            assert not nxt.practice and nxt.condition == trials[i].condition
            assert all(t.condition.interface != nxt.condition.interface for t in trials[:i])
        assert [t.index for t in trials] == list(range(1, 16))
        assert len({t.stem for t in trials}) == len({t.seed for t in trials}) == 15
    d = design(plan)["rounds"]["main"]
    assert d["rows"] == 6 and d["balanced"] and d["participants"]["P3"]["row"] == 2


def test_interface_blocks_keep_each_interface_together_and_counterbalance_interfaces() -> None:
    plan = plan_from_dict(_plan(order="interface_blocks"))
    firsts = []
    for k in range(6):
        order = condition_order(plan, k)
        ifaces = [c.interface for c in order]
        blocks = [ifaces[i] for i in range(0, 6, 2)]
        assert ifaces == [b for b in blocks for _ in range(2)]  # both tasks of an interface back to back
        firsts.append([["master", "pad", "phone"].index(b) for b in blocks])
    assert firsts == balanced_latin_square(3)


def test_factors_multiply_the_conditions_and_add_their_flags() -> None:
    data = _plan()
    data["factors"] = [{"name": "delay", "levels": {"none": [], "d150": ["--inject-delay", "150"]}}]
    plan = plan_from_dict(data)
    conds = plan.conditions()
    assert len(conds) == 12 and conds[1].id == "master+pin+delay=d150"
    assert plan.factor_flags(conds[1]) == ("--inject-delay", "150")
    assert len(balanced_latin_square(len(conds))) == 12


@pytest.mark.parametrize(("change", "message"), [
    (lambda d: d["interfaces"][0].update(driver="joystik"), "unknown driver 'joystik'; choose one of: scripted"),
    (lambda d: d["tasks"][0].update(world="mars"), "unknown world 'mars'; choose one of: empty, pin_place"),
    (lambda d: d["study"].update(colour="red"), "unknown key(s) colour; valid keys: name, seed"),
    (lambda d: d["study"].update(order="random"), "choose one of: conditions, interface_blocks"),
    (lambda d: d["tasks"][0].update(flags=["--record", "x.rrd"]), "--record is set by the study runner"),
    (lambda d: d["participants"].append({"id": "P1"}), "repeated: P1"),
    (lambda d: d["participants"][0].update(id="P 1"), "must be letters, digits"),
    (lambda d: d.update(rounds=[{"name": "r1", "participants": ["P9"]}]), "unknown participant(s) P9; choose from"),
    (lambda d: d["interfaces"][0].update(virtual={"lag": 1.0}), "unknown virtual key(s) lag; valid keys: reaction"),
    (lambda d: d["study"].update(repetitions=1.5), "study.repetitions must be an integer"),
])
def test_plan_errors_name_the_value_and_the_valid_choices(change, message: str) -> None:
    data = _plan()
    change(data)
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        plan_from_dict(data)


def test_worked_example_is_the_dissertations_design() -> None:
    plan = load_plan(EXAMPLE)
    assert [p.trade for p in plan.participants] == ["Fitter", "Boilermaker", "Fitter", "Rigger Supervisor", "Fitter"]
    assert plan.participants[3].machinery_qualifications == ("20ton Crane", "Elevated Work Platform", "Grader")
    assert plan.participants[3].computer_literacy == "Office suite, GSAP"
    assert [i.driver for i in plan.interfaces] == ["master_arm", "gamepad", "phone"]
    assert [t.world for t in plan.tasks] == ["pin_place", "hoist_chain"]
    mk1, mk2 = plan.rounds
    assert plan.interface(mk1, "joystick").flags == ("--gamepad-mapping", "mk1")
    assert plan.interface(mk2, "joystick").flags == ("--gamepad-mapping", "mk2")
    assert plan.round_participants(mk2) == ["P2"] and len(plan.round_participants(mk1)) == 5
    assert SkillProfile().on(plan.interface(mk1, "master_arm")).reaction_delay_ms == pytest.approx(420.0)


def test_skill_profile_reaches_the_session_flags() -> None:
    flags = SkillProfile(reaction_delay_ms=200, noise_ms=30, lapse=0.02, overshoot=1.0, speed_scale=0.5).flags(
        ("--max-linear", "0.4"))
    pairs = dict(zip(flags[::2], flags[1::2], strict=True))
    assert pairs == {"--inject-delay": "200.0", "--inject-jitter": "30.0", "--inject-loss": "0.020",
                     "--scripted-full-stick-m": "0.0500", "--scripted-full-stick-rad": "0.1250",
                     "--max-linear": "0.2000", "--max-angular": "0.2500"}

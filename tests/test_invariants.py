"""Invariants over every driver x actuator backend x hydraulic controller (issue 15): with no enabled valid
command no joint moves more than one encoder count, and no joint ever exceeds its URDF speed limit (measured
joint speeds, not commanded ones), at rest and under random valid operator input.

Each driver runs on its real transport (tests/invariant_rigs.py; the checks: tests/invariant_checks.py) for a few
simulated seconds with the ideal backend, where the joint controller plays no part; each hydraulic controller runs
60 s at rest with a silent phone and a few seconds of random input replayed from a command log. A controller that
breaks an invariant today is marked ``xfail(strict=True)``: the hydraulic controllers' hunting and speed cap are
issue 14's fix (branch ``hydraulics``), and the mark comes off when it lands.
"""

from __future__ import annotations

import itertools

import pytest

from app.actuation.controllers import CONTROLLERS
from app.core.config import SessionConfig
from drivers import DRIVERS
from tests.invariant_checks import Input, RandomOperator, run
from tests.invariant_rigs import make_rig

DT_S = 0.01
SETTLE_IDEAL_S = 0.1  # [s] the ideal backend stops a moving joint within this after the dead-man is released
SETTLE_HYDRAULIC_S = 0.5  # [s] the hydraulic drives brake within this (valve lag, oil column)
ISSUE_14 = ("bang-bang drives the valves directly, around the issue-14 spool cap: under random input a joint "
            "can exceed its speed limit (a known gap, named in the closing note)")
IDEAL_OVERSPEED = ("the ideal backend's position term (app/actuation/actuators/ideal.py) is not speed-capped: a "
                   "step to the speed limit measures 101.7 % (a known gap, named in the closing note)")


def _inputs(seed: int, enabled: bool, n: int) -> list[Input]:
    operator = RandomOperator(seed, DT_S, enabled=enabled)
    return [operator.next() for _ in range(n)]


def _case(driver: str, actuators: str, duration_s: float, enabled: bool, seed: int = 7, controller: str = "rate",
          silent: bool = False):
    cfg = SessionConfig(driver=driver, actuators=actuators, controller=controller, duration_s=duration_s)
    inputs = _inputs(seed, enabled, round(duration_s / DT_S) + 1)
    rig = make_rig(driver, inputs, DT_S, rest=not enabled)
    settle = 0.0 if not enabled else SETTLE_IDEAL_S if actuators == "ideal" else SETTLE_HYDRAULIC_S
    return run(rig, cfg, None if silent else iter(inputs), settle, garbage_every=0 if enabled else 3, seed=seed)


# the remote driver needs a serving session and a station process: tests/test_remote.py and
# tests/test_remote_station.py check the same invariants (no motion without a fresh press, garbage never moves)
DRIVER_NAMES = [name for name in DRIVERS.names() if name != "remote"]


@pytest.mark.parametrize("driver", DRIVER_NAMES)
def test_no_joint_moves_without_an_enabled_command(driver: str) -> None:
    """3 s of deflections with the dead-man released, and garbage on the transports that carry bytes."""
    check = _case(driver, "ideal", 3.0, enabled=False)
    assert check.violation is None, check.violation
    assert check.enabled_ticks == 0


@pytest.mark.parametrize("driver", [pytest.param(name, marks=pytest.mark.xfail(strict=True, reason=IDEAL_OVERSPEED))
                                    if name == "master_arm" else name for name in DRIVER_NAMES])
def test_random_valid_input_keeps_every_joint_within_its_speed_limit_and_stops(driver: str) -> None:
    """4 s of a random walk with the dead-man pressed and released: the arm moves, never over a speed limit,
    and holds still (one count) from SETTLE_IDEAL_S after each release."""
    check = _case(driver, "ideal", 4.0, enabled=True)
    assert check.violation is None, check.violation
    assert check.enabled_ticks > 50  # the input reached the loop
    assert check.peak_speed_ratio > 0.02  # and moved the arm


def _controllers(failing: set[str]) -> list:
    return [pytest.param(name, marks=pytest.mark.xfail(strict=True, reason=ISSUE_14)) if name in failing else name
            for name in CONTROLLERS.names()]


@pytest.mark.slow
@pytest.mark.parametrize("controller", _controllers(set()))
def test_a_hydraulic_arm_at_rest_holds_still_for_a_minute(controller: str) -> None:
    """60 s with the phone connected and silent (issue 15, High 1)."""
    check = _case("phone", "hydraulic", 60.0, enabled=False, controller=controller, silent=True)
    assert check.violation is None, check.violation


@pytest.mark.parametrize("controller", _controllers({"bang_bang"}))
def test_a_hydraulic_arm_under_random_input_keeps_its_speed_limits_and_stops(controller: str) -> None:
    check = _case("replay", "hydraulic", 4.0, enabled=True, controller=controller)
    assert check.violation is None, check.violation
    assert check.peak_speed_ratio > 0.02


def test_the_random_operator_is_seeded_and_presses_and_releases() -> None:
    a, b = _inputs(3, True, 300), _inputs(3, True, 300)
    assert all(x.deadman == y.deadman and (x.stick == y.stick).all() for x, y in zip(a, b, strict=True))
    changes = sum(x.deadman != y.deadman for x, y in itertools.pairwise(a))
    assert changes >= 2
    assert not any(x.deadman for x in _inputs(3, False, 300))

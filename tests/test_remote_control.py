"""Who may move the arm in a remote session (drivers/remote/control.py): first claim wins, later stations are
refused, a lost holder frees control with a fault, motion needs a fresh dead-man press after every change, any
station latches the e-stop and only the holder resets it."""

from __future__ import annotations

from drivers.remote.control import ControlState


def _two_stations() -> ControlState:
    c = ControlState()
    c.appeared("a")
    c.appeared("b")
    return c


def test_the_first_claim_wins_and_later_ones_are_refused() -> None:
    c = _two_stations()
    assert c.claim("a") == "granted" and c.claim("b") == "refused" and c.claim("a") == "granted"
    assert c.holder == "a" and c.counts["claims_refused"] == 1
    assert c.release("b") == "not_holder" and c.release("a") == "released" and c.claim("b") == "granted"


def test_a_station_without_a_liveliness_token_cannot_claim() -> None:
    c = ControlState()
    assert c.claim("ghost") == "refused" and c.holder == ""


def test_motion_needs_a_released_dead_man_first_after_a_claim() -> None:
    c = _two_stations()
    c.claim("a")
    assert c.gate(True) is False  # held at the claim: no motion
    assert c.gate(False) is False and c.armed
    assert c.gate(True) is True


def test_a_lost_holder_frees_control_with_a_fault_until_a_fresh_press() -> None:
    c = _two_stations()
    c.claim("a")
    c.gate(False)
    assert c.gate(True)
    assert c.vanished("a") and c.holder == "" and "lost" in c.fault
    assert c.gate(True) is False  # nobody holds control
    assert not c.vanished("b")  # an observer leaving changes nothing
    c.appeared("a")
    c.claim("a")
    assert c.gate(True) is False and c.fault  # the dead-man still held from before the loss: no motion
    assert c.gate(False) is False and c.fault == ""
    assert c.gate(True)


def test_an_observer_latches_the_estop_and_only_the_holder_resets_it() -> None:
    c = _two_stations()
    c.claim("a")
    c.gate(False)
    assert c.estop("b") and not c.estop("a")  # latched once
    assert c.estopped and c.gate(True) is False and c.gate(False) is False
    assert not c.reset("b") and c.estopped and c.counts["resets_refused"] == 1
    assert c.reset("a") and not c.estopped
    assert c.gate(True) is False  # a fresh press after the reset
    c.gate(False)
    assert c.gate(True)

"""Latency, jitter and loss injection on the command path, and the measured input-to-valve latency."""

from __future__ import annotations

import numpy as np
import pytest

from app.core.config import InjectionConfig, SessionConfig
from app.core.errors import ConfigError
from app.operator.hooks import build_hooks
from app.session.hooks import SessionHook
from app.session.injection import InjectedDriver, InjectionHook, LatencyHook
from app.session.loop import Session
from tests.conftest import ConstantDriver


def _run(duration_s: float = 3.0, **injection: float) -> tuple[dict, np.ndarray]:
    cfg = SessionConfig(actuators="ideal", duration_s=duration_s, injection=InjectionConfig(**injection))
    hooks = build_hooks(cfg)
    latency = next(h for h in hooks if isinstance(h, LatencyHook))
    seen = []

    class Keep(SessionHook):  # the per-tick value the recording gets
        def after_tick(self, session, tick) -> None:
            seen.append(latency.value)

    with Session(cfg, hooks=[*hooks, Keep()]) as session:
        metrics = session.run()
    return metrics, np.array(seen)


def test_an_injected_200_ms_delay_is_measured_as_200_ms() -> None:
    metrics, per_tick = _run(delay_ms=200)
    lat = metrics["input_to_valve_latency_s"]
    assert lat["mean"] == pytest.approx(0.2, abs=0.011) and lat["max"] <= 0.21 + 1e-9
    assert np.median(per_tick[per_tick > 0]) == pytest.approx(0.2, abs=1e-9)
    assert metrics["injection"]["lost"] == 0 and metrics["injection"]["delivered"] > 200
    plain, _ = _run()
    assert plain["input_to_valve_latency_s"]["max"] < 1e-6  # the scripted operator's input acts the same tick
    assert "injection" not in plain


def test_jitter_and_loss_are_seeded_and_counted() -> None:
    first, lat1 = _run(duration_s=2.0, delay_ms=100, jitter_ms=40, loss=0.2)
    second, lat2 = _run(duration_s=2.0, delay_ms=100, jitter_ms=40, loss=0.2)
    assert np.array_equal(lat1, lat2) and first["final_q"] == second["final_q"]  # same seed, same link
    counts = first["injection"]
    assert 0.1 < counts["lost"] / counts["sent"] < 0.3
    lat = first["input_to_valve_latency_s"]
    assert lat["p50"] >= 0.06 - 1e-9 and lat["max"] <= 0.14 + 0.1  # delay +- jitter, plus held commands
    assert lat["mean"] > 0.09


def test_delayed_input_still_moves_the_arm_and_stale_input_does_not() -> None:
    inner = ConstantDriver(enable=True, twist=(0.5, 0, 0, 0, 0, 0))
    link = InjectedDriver(inner, delay_s=0.3)
    assert link.stale_after_s == pytest.approx(inner.stale_after_s + 0.3)
    cfg = SessionConfig(actuators="ideal", duration_s=None)
    with Session(cfg, driver=inner, hooks=[InjectionHook(0.3, 0.0, 0.0)]) as session:
        for _ in range(25):
            session.tick()
        assert np.max(np.abs(session.observation.qd)) < 1e-9  # nothing has arrived in the first 0.3 s
        for _ in range(20):
            session.tick()
        assert np.max(np.abs(session.observation.qd)) > 0.01


def test_bad_injection_values_are_rejected() -> None:
    with pytest.raises(ConfigError, match="loss"):
        InjectedDriver(ConstantDriver(), loss=1.0)

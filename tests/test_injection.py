"""Latency, jitter and loss injection on the command path, and the measured input-to-valve latency."""

from __future__ import annotations

import numpy as np
import pytest

from app.core.config import InjectionConfig, SessionConfig
from app.core.errors import ConfigError
from app.core.feedback import Feedback
from app.operator.hooks import build_hooks
from app.session.hooks import SessionHook
from app.session.injection import InjectedDriver
from app.session.loop import Session
from tests.conftest import ConstantDriver


class Keep(SessionHook):
    """The per-tick input-to-valve latency [s] every hook (and the recording) gets."""

    def __init__(self) -> None:
        self.seen: list[float] = []

    def after_tick(self, ctx) -> None:
        self.seen.append(ctx.latency_s)


def _cfg(duration_s: float | None = 3.0, **injection: float) -> SessionConfig:
    return SessionConfig(actuators="ideal", duration_s=duration_s, injection=InjectionConfig(**injection))


def _run(duration_s: float = 3.0, **injection: float) -> tuple[dict, np.ndarray]:
    cfg = _cfg(duration_s, **injection)
    keep = Keep()
    with Session(cfg, hooks=[*build_hooks(cfg), keep]) as session:
        metrics = session.run()
    return metrics, np.array(keep.seen)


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


class Device(ConstantDriver):
    """A connected device with an e-stop and counters, which records the feedback it is sent."""

    estopped = False

    def __init__(self, **fields: object) -> None:
        super().__init__(**fields)
        self.feedback: list[Feedback] = []
        self.connects = 0

    def connect(self) -> None:
        super().connect()
        self.connects += 1

    def counters(self) -> dict[str, int]:
        return {"frames": 7}

    def send_feedback(self, feedback: Feedback) -> None:
        self.feedback.append(feedback)


def test_delayed_input_still_moves_the_arm_and_stale_input_does_not() -> None:
    inner = Device(enable=True, twist=(0.5, 0, 0, 0, 0, 0))
    link = InjectedDriver(inner, delay_s=0.3)
    assert link.stale_after_s == pytest.approx(inner.stale_after_s + 0.3)
    with Session(_cfg(None, delay_ms=300), driver=inner) as session:
        assert isinstance(session.driver, InjectedDriver) and session.driver.inner is inner
        assert inner.connects == 1  # connected once, through the link that was put around it before
        for _ in range(25):
            session.tick()
        assert np.max(np.abs(session.observation.qd)) < 1e-9  # nothing has arrived in the first 0.3 s
        for _ in range(20):
            session.tick()
        assert np.max(np.abs(session.observation.qd)) > 0.01
        inner.estopped = True  # the rest of the contract passes the link undelayed
        session.tick()
        assert session.driver.estopped and inner.feedback[-1].estop
        assert len(inner.feedback) == 46
        metrics = session.summary()
    assert metrics["driver_counters"] == {"frames": 7}
    assert metrics["injection"]["delay_s"] == pytest.approx(0.3) and metrics["injection"]["delivered"] > 10


def test_bad_injection_values_are_rejected() -> None:
    with pytest.raises(ConfigError, match="loss"):
        InjectedDriver(ConstantDriver(), loss=1.0)

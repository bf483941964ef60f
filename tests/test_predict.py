"""The predictive display: under a fixed injected delay the ghost arm is the pose the arm reaches one delay later
(kinematic case, ideal actuators), without delay it is the arm, and the recording carries it."""

from __future__ import annotations

import math

import numpy as np
from rerun.chunk import RrdReader

from app.core.aids_config import AidsConfig
from app.core.config import InjectionConfig, SessionConfig
from app.core.observation import Observation
from app.recording.read import read_series
from app.session.loop import Session
from app.session.predict import PredictiveDisplay
from tests.conftest import ConstantDriver


class Wave(ConstantDriver):
    """A twist that keeps changing (every axis a sine of its own period), dead-man held."""

    def poll(self, now_s: float, obs: Observation | None):
        self.fields["twist"] = tuple(0.7 * math.sin(now_s * w + p) for w, p in
                                     zip((2.1, 1.3, 2.9, 1.7, 2.3, 3.1), (0.0, 1.0, 2.0, 0.5, 1.5, 2.5), strict=True))
        return super().poll(now_s, obs)


def _run(delay_ms: float, ticks: int, **cfg: object) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
    ghost = PredictiveDisplay()
    config = SessionConfig(actuators="ideal", duration_s=None, injection=InjectionConfig(delay_ms=delay_ms),
                           aids=AidsConfig(aids="predict"), **cfg)
    rows: list[tuple[np.ndarray, ...]] = []
    with Session(config, driver=Wave(enable=True), hooks=[ghost]) as session:
        for _ in range(ticks):
            session.tick()
            kin = session.kinematics
            rows.append((ghost.q.copy(), ghost.tool.position.copy(), kin.q_true.copy(), kin.pose.position.copy(),
                         np.array([ghost.horizon_s])))
        metrics = session.summary()
    ghost_q, ghost_tool, q, tool, horizon = (np.array(c) for c in zip(*rows, strict=True))
    return ghost_q, ghost_tool, q, tool, {"horizon": horizon[:, 0], "metrics": metrics}


def test_the_ghost_arm_equals_the_arms_later_pose_under_a_fixed_delay() -> None:
    ghost_q, ghost_tool, q, tool, info = _run(200.0, 220)
    m = 20  # the delay in ticks at 100 Hz
    assert np.allclose(info["horizon"][m + 1:], 0.2)
    k = np.arange(m + 1, len(q) - m)
    assert np.abs(ghost_q[k] - q[k + m]).max() < 1e-3  # [rad]
    assert np.linalg.norm(ghost_tool[k] - tool[k + m], axis=1).max() < 1e-3  # [m]
    assert np.linalg.norm(tool[k] - tool[k + m], axis=1).max() > 0.02  # the delayed arm itself is far behind
    assert info["metrics"]["predict"]["error_m_max"] < 1e-3


def test_without_a_delay_the_ghost_is_the_arm() -> None:
    ghost_q, _, q, _, info = _run(0.0, 30)
    assert np.array_equal(ghost_q, q) and np.all(info["horizon"] == 0.0)


def test_the_recording_carries_the_translucent_ghost_and_its_telemetry(tmp_path) -> None:
    path = tmp_path / "ghost.rrd"
    _run(100.0, 40, record_path=path)
    paths = {chunk.entity_path for chunk in RrdReader(path).stream()}
    assert {"/telemetry/aids/predict/horizon_s", "/telemetry/aids/predict/tool_pose"} <= set(read_series(path))
    ghost = {p for p in paths if p.startswith("/ghost/")}
    assert any(p.endswith("/boxes") for p in ghost) and any(p.startswith("/ghost/palm") for p in ghost), ghost

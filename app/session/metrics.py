"""Per-session metrics gathered by the loop and written by ``--metrics-out`` (see README "Metrics")."""

from __future__ import annotations

from collections import Counter
from typing import TYPE_CHECKING, Any

import numpy as np

from app.core.config import SessionConfig
from app.session.tracking import TwistTracking

if TYPE_CHECKING:
    from app.session.loop import Session


class SessionMetrics:
    """Counters and accumulators updated once per control tick."""

    def __init__(self, cfg: SessionConfig, velocity_limit: np.ndarray) -> None:
        self.cfg = cfg
        self.velocity_limit = velocity_limit
        self.tracking = TwistTracking(cfg.max_linear_mps, cfg.max_angular_radps, cfg.loop_dt_s)
        self.max_speed_ratio = 0.0
        self.rejected_commands = 0
        self.missing_commands = 0
        self.driver_errors = 0
        self.late_ticks = 0
        self.limiter_ticks: Counter[str] = Counter()
        self.events: list[dict[str, Any]] = []

    def add_tick(self, commanded: np.ndarray, achieved: np.ndarray, qd: np.ndarray, limiter: str) -> None:
        """Commanded and achieved world twists (6,), measured joint speeds (n,) [rad/s], active limiter."""
        self.tracking.add(commanded, achieved)
        self.max_speed_ratio = max(self.max_speed_ratio, float(np.max(np.abs(qd) / self.velocity_limit)))
        if limiter:
            self.limiter_ticks[limiter] += 1

    def summary(self, session: Session, wall_time_s: float, end_reason: str) -> dict[str, Any]:
        """The metrics dictionary written as JSON."""
        cfg = self.cfg
        sim_time = session.time_s
        out = {
            "world": cfg.world,
            "driver": cfg.driver,
            "resolver": cfg.resolver,
            "actuators": cfg.actuators,
            "controller": cfg.controller if cfg.actuators != "ideal" else None,
            "urdf": str(cfg.urdf),
            "seed": cfg.seed,
            "end_reason": end_reason,
            "sim_time_s": sim_time,
            "wall_time_s": wall_time_s,
            "real_time_factor": sim_time / wall_time_s if wall_time_s > 0 else None,
            "control_ticks": session.timer.ticks,
            "overruns": session.timer.overruns,
            "late_ticks": self.late_ticks,
            "rejected_commands": self.rejected_commands,
            "missing_commands": self.missing_commands,
            "driver_errors": self.driver_errors,
            "max_joint_speed_ratio": self.max_speed_ratio,
            "twist_tracking": self.tracking.summary(),
            "limiter_ticks": dict(self.limiter_ticks),
            "timing_us": session.timer.report(),
            "final_q": [float(v) for v in session.observation.q],
            "events": self.events[-200:],
        }
        counters = getattr(session.driver, "counters", None)
        if counters is not None:
            out["driver_counters"] = dict(counters())
        for hook in session.hooks:
            out.update(hook.metrics())
        return out

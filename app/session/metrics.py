"""Per-session metrics gathered by the loop and written by ``--metrics-out`` (see README "Metrics")."""

from __future__ import annotations

from array import array
from collections import Counter
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from app.core.config import SessionConfig
from app.session.timing import CycleTimer
from app.session.tracking import TwistTracking


class SessionMetrics:
    """Counters and accumulators updated once per control tick."""

    def __init__(self, cfg: SessionConfig, velocity_limit: np.ndarray) -> None:
        self.cfg = cfg
        self.velocity_limit = velocity_limit
        self.tracking = TwistTracking(cfg.max_linear_mps, cfg.max_angular_radps, cfg.loop_dt_s)
        self.max_speed_ratio = 0.0
        self.late_ticks = 0
        self.limiter_ticks: Counter[str] = Counter()
        self.events: list[dict[str, Any]] = []
        self.enabled_latency_s = array("d")  # input-to-valve latency [s] of the ticks with the dead-man held

    def add_tick(self, commanded: np.ndarray, achieved: np.ndarray, qd: np.ndarray, limiter: str) -> None:
        """Commanded and achieved world twists (6,), measured joint speeds (n,) [rad/s], active limiter."""
        self.tracking.add(commanded, achieved)
        self.max_speed_ratio = max(self.max_speed_ratio, float((np.abs(qd) / self.velocity_limit).max()))
        if limiter:
            self.limiter_ticks[limiter] += 1

    def add_latency(self, latency_s: float, enabled: bool) -> None:
        """The tick's input-to-valve latency [s]; only ticks acting on an enabled command enter the statistics."""
        if enabled:
            self.enabled_latency_s.append(latency_s)

    def latency_summary(self) -> dict[str, float] | None:
        """Mean, median, p95 and max [s] of the input-to-valve latency over the enabled ticks (None: none)."""
        lat = np.frombuffer(self.enabled_latency_s, dtype=float)
        if not lat.size:
            return None
        return {"mean": float(lat.mean()), "p50": float(np.percentile(lat, 50)),
                "p95": float(np.percentile(lat, 95)), "max": float(lat.max())}

    def summary(self, sim_time_s: float, timer: CycleTimer, final_q: np.ndarray, counts: Mapping[str, int],
                wall_time_s: float, end_reason: str, parts: Iterable[Mapping[str, object]] = ()) -> dict[str, Any]:
        """The metrics dictionary written as JSON: the loop time [s] reached, its cycle timer, the final joint
        angles [rad] (n,), the input gate's ``counts`` (rejected_commands, missing_commands, driver_errors),
        and ``parts`` merged in order (task, lights, driver counters, injection, hooks)."""
        cfg = self.cfg
        sim_time = sim_time_s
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
            "control_ticks": timer.ticks,
            "overruns": timer.overruns,
            "late_ticks": self.late_ticks,
            "rejected_commands": counts["rejected_commands"],
            "missing_commands": counts["missing_commands"],
            "driver_errors": counts["driver_errors"],
            "max_joint_speed_ratio": self.max_speed_ratio,
            "twist_tracking": self.tracking.summary(),
            "limiter_ticks": dict(self.limiter_ticks),
            "timing_us": timer.report(),
            "final_q": [float(v) for v in final_q],
            "events": self.events[-200:],
            "input_to_valve_latency_s": self.latency_summary(),
        }
        for part in parts:
            out.update(part)
        return out

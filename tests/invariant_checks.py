"""The invariant suite's operator and checks (tests/test_invariants.py): a seeded random operator, the per-tick
invariant checker (a session hook) and the run loop that feeds a driver's transport one input per tick."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from app.core.config import SessionConfig
from app.robot.robot_model import RobotModel
from app.session.hooks import SessionHook

if TYPE_CHECKING:
    from tests.invariant_rigs import InputRig

COUNT_RAD = 2 * np.pi / 1024  # one count of the arm's 10-bit joint encoders [rad]


@dataclass(frozen=True)
class Input:
    """One tick of operator input: dead-man, stick (6,) in [-1, 1], master-arm joint angles [rad] (7,)."""

    deadman: bool
    stick: np.ndarray
    master_rad: np.ndarray


class RandomOperator:
    """A seeded random walk of operator input: the stick wanders (steps of ``step`` per tick, clipped to
    [-1, 1]), the dead-man is held and released for stretches of 0.3-1.2 s (``enabled=False``: never held)."""

    def __init__(self, seed: int, dt_s: float, enabled: bool = True, step: float = 0.08,
                 master_limit_rad: float = 0.6) -> None:
        self.rng, self.dt_s, self.enabled, self.step = np.random.default_rng(seed), dt_s, enabled, step
        self.master_limit_rad = master_limit_rad
        self.stick, self.master = np.zeros(6), np.zeros(7)
        self.deadman, self._switch_s, self.t_s = False, 0.3, 0.0

    def next(self) -> Input:
        """The input of the next tick."""
        rng = self.rng
        self.t_s += self.dt_s
        if self.t_s >= self._switch_s:
            self.deadman = self.enabled and not self.deadman
            self._switch_s = self.t_s + rng.uniform(0.3, 1.2)
        self.stick = np.clip(self.stick + rng.normal(0.0, self.step, 6), -1.0, 1.0)
        self.master = np.clip(self.master + rng.normal(0.0, 0.01, 7), -self.master_limit_rad, self.master_limit_rad)
        return Input(self.deadman, self.stick.copy(), self.master.copy())


class Invariants(SessionHook):
    """Checks every tick: no joint faster than its URDF speed limit (measured), and with no enabled command
    no joint more than one encoder count from where it was ``settle_s`` after the command stopped (a moving
    arm needs that long to brake). :attr:`violation` is the first broken rule (None: none yet)."""

    def __init__(self, velocity_limit: np.ndarray, settle_s: float, count_rad: float = COUNT_RAD) -> None:
        self.inv_limit, self.settle_s, self.count_rad = 1.0 / np.asarray(velocity_limit), settle_s, count_rad
        self.violation: str | None = None
        self.peak_speed_ratio = 0.0
        self.peak_drift_counts = 0.0
        self.enabled_ticks = 0
        self._stopped_s: float | None = None
        self._anchor: np.ndarray | None = None

    def after_tick(self, ctx) -> None:
        kin, t = ctx.kinematics, ctx.time_s
        ratio = float(np.max(np.abs(kin.qd_true) * self.inv_limit))
        self.peak_speed_ratio = max(self.peak_speed_ratio, ratio)
        if ratio > 1.0 + 1e-6 and self.violation is None:
            joint = int(np.argmax(np.abs(kin.qd_true) * self.inv_limit))
            self.violation = f"t={t:.2f} s: joint {joint} at {100 * ratio:.1f} % of its speed limit"
        if ctx.command.enable:
            self.enabled_ticks += 1
            self._stopped_s, self._anchor = None, None
            return
        if self._stopped_s is None:
            self._stopped_s = t - ctx.dt_s
        if self._anchor is None:
            if t - self._stopped_s >= self.settle_s - 1e-9:
                self._anchor = kin.q_true.copy()
            return
        drift = float(np.max(np.abs(kin.q_true - self._anchor))) / self.count_rad
        self.peak_drift_counts = max(self.peak_drift_counts, drift)
        if drift > 1.0 and self.violation is None:
            joint = int(np.argmax(np.abs(kin.q_true - self._anchor)))
            self.violation = (f"t={t:.2f} s: joint {joint} moved {drift:.2f} encoder counts with no enabled "
                              f"command (since t={self._stopped_s + self.settle_s:.2f} s)")


def run(rig: InputRig, cfg: SessionConfig, inputs: Iterator[Input] | None, settle_s: float,
        garbage_every: int = 0, seed: int = 0) -> Invariants:
    """Run ``cfg.duration_s`` of ticks, feeding one input per tick (None: the device stays silent) and garbage
    every ``garbage_every``-th tick where the transport carries bytes; stops at the first violation."""
    check = Invariants(RobotModel(cfg.urdf, cfg.tool_link).velocity_limit, settle_s)
    rng = np.random.default_rng(seed)
    try:
        with rig.session(cfg, [check]) as session:
            for tick in range(round(cfg.duration_s * cfg.loop_hz)):
                if inputs is not None:
                    rig.feed(next(inputs))
                if garbage_every and rig.garbage_ok and tick % garbage_every == 0:
                    rig.garbage(rng)
                rig.settle()
                session.tick()
                if check.violation is not None:
                    break
    finally:
        rig.close()
    return check

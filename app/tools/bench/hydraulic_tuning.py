"""Joint position control on the Appendix B.4 rig: step-response metrics and the seed's PID tuning procedure.

The rig is the B.2 cylinder-driven joint plus the ``[bench.b4]`` overrides (valve lag, friction).
Tuning (B.4.1, "Tuning PID Controls" 2013): P only, raised by a quarter each time until successive
overshoot peaks decay to about a quarter; then the smallest I that removes the remaining steady-state
error (none if there is none to remove); then D raised until the overshoot is gone, and no further: too
much D with the valve lag starts a slow limit cycle, so a D that rings more than P alone is rejected.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from app.actuation.controllers import make_controller
from app.actuation.hydraulics.params import _merge
from app.tools.bench.hydraulic_rig import JointRig, Trace, bench_spec, mass_on_link

QUARTER = 0.25  # [-] target ratio of successive overshoot peaks
P_START_PER_S, P_STEP = 2.0, 1.25  # first proportional gain [1/s] and its growth per trial ("a quarter more")
STEADY_TOLERANCE_RAD = 1e-4  # [rad] steady-state error the integral term must remove
NO_OVERSHOOT = 0.02  # [-] overshoot below 2 % of the step counts as none
CROSSING_BAND = 0.01  # [-] an oscillation counts once the error swings past +-1 % of the step


def b4_rig(config: dict[str, Any], k: int, model: str = "full") -> JointRig:
    """k copies of the B.4 joint (the B.2 cylinder joint with the ``[bench.b4]`` drive overrides)."""
    bench = config["bench"]
    drive = {key: bench["b4"][key] for key in ("damping", "spool_time_constant_s") if key in bench["b4"]}
    spec = bench_spec(_merge(config, {"bench": {"b2": drive}}), "b2")
    mass, link = bench["b2"]["mass_kg"], spec.linkage.b_m
    return JointRig(spec, model, k, mass * link * link, mass_on_link(mass, link))


@dataclass(frozen=True)
class StepMetrics:
    """Step response of one run.

    Attributes:
        overshoot: largest excursion past the target / step [-].
        decay_ratio: second overshoot peak / first [-] (0 with fewer than two peaks).
        steady_error_rad: mean error over the last 10 % of the run [rad].
        tail_rms_rad: RMS error over the last second [rad].
        tail_swing_rad: peak-to-peak error over the last second [rad].
        crossings: swings of the error across the +-1 % band after the first (0-1: no oscillation).
        rise_time_s: time to 90 % of the step [s] (inf if never reached).
    """

    overshoot: float
    decay_ratio: float
    steady_error_rad: float
    tail_rms_rad: float
    tail_swing_rad: float
    crossings: int
    rise_time_s: float


def step_metrics(t_s: np.ndarray, q: np.ndarray, start: float, target: float) -> StepMetrics:
    """Metrics of one joint trace ``q`` (T,) [rad] stepping from ``start`` to ``target``."""
    step = target - start
    e = (q - target) / step  # > 0: past the target
    peaks = [e[i] for i in range(1, len(e) - 1) if e[i] > 0 and e[i] > e[i - 1] and e[i] >= e[i + 1]]
    tail = t_s >= t_s[-1] - 1.0
    risen = np.flatnonzero(e > -0.1)
    band = np.where(e > CROSSING_BAND, 1, np.where(e < -CROSSING_BAND, -1, 0))
    signs = band[band != 0]
    return StepMetrics(overshoot=float(max(e.max(), 0.0)),
                       decay_ratio=float(peaks[1] / peaks[0]) if len(peaks) > 1 else 0.0,
                       steady_error_rad=float(np.mean(q[-max(1, len(q) // 10):]) - target),
                       tail_rms_rad=float(np.sqrt(np.mean((q[tail] - target) ** 2))),
                       tail_swing_rad=float(np.ptp(q[tail])),
                       crossings=max(0, int(np.count_nonzero(np.diff(signs))) - 1),
                       rise_time_s=float(t_s[risen[0]]) if risen.size else float("inf"))


def step_runs(config: dict[str, Any], controller: str, gains: dict[str, Any], sample_hz: float, k: int = 1,
              model: str = "full") -> tuple[Trace, list[StepMetrics]]:
    """k B.4 step responses (gains may hold (k,) arrays) sampled at ``sample_hz``; traces and metrics."""
    b4 = config["bench"]["b4"]
    rig = b4_rig(config, k, model)
    ctrl = make_controller(controller, k, gains)
    trace = rig.run(b4["start_rad"], b4["duration_s"], config["bench"]["dt_s"], controller=ctrl,
                    target=b4["target_rad"], sample_hz=sample_hz)
    return trace, [step_metrics(trace.t_s, trace.q[:, i], b4["start_rad"], b4["target_rad"]) for i in range(k)]


@dataclass(frozen=True)
class PidTuning:
    """Gains the procedure chose and what it saw: P trials [1/s] with their decay ratios, I and D trials."""

    kp_per_s: float
    ki_per_s2: float
    kd: float
    p_trials: list[float]
    p_ratios: list[float]
    i_trials: list[float]
    i_errors_rad: list[float]
    d_trials: list[float]
    d_overshoots: list[float]


def tune_pid(config: dict[str, Any], trials: int = 20, sample_hz: float = 10000.0) -> PidTuning:
    """The seed's quarter-amplitude-decay procedure on the B.4 rig at ``sample_hz``."""
    p = P_START_PER_S * P_STEP ** np.arange(trials)
    base = {"feedforward": False}
    _, runs = step_runs(config, "pid", base | {"kp_per_s": p, "ki_per_s2": 0.0, "kd": 0.0}, sample_hz, trials)
    ratios = [m.decay_ratio for m in runs]
    reached = [i for i, r in enumerate(ratios) if r >= QUARTER]
    last = reached[0] if reached else trials - 1
    best = min(range(max(0, last - 1), last + 1), key=lambda i: abs(ratios[i] - QUARTER))
    kp, ringing = float(p[best]), runs[best].tail_rms_rad
    i_gains = kp * np.array([0.0, 0.01, 0.03, 0.1, 0.3, 1.0])
    _, runs = step_runs(config, "pid", base | {"kp_per_s": kp, "ki_per_s2": i_gains, "kd": 0.0}, sample_hz,
                        len(i_gains))
    errors = [abs(m.steady_error_rad) for m in runs]
    ki = float(next((g for g, err in zip(i_gains, errors, strict=True) if err < STEADY_TOLERANCE_RAD), 0.0))
    d_gains = 0.01 * 2.0 ** np.arange(12)
    _, runs = step_runs(config, "pid", base | {"kp_per_s": kp, "ki_per_s2": ki, "kd": d_gains}, sample_hz,
                        len(d_gains))
    overshoots = [m.overshoot for m in runs]
    calm = [m.overshoot < NO_OVERSHOOT and m.tail_rms_rad <= ringing for m in runs]
    kd = float(next((g for g, ok in zip(d_gains, calm, strict=True) if ok), 0.0))
    return PidTuning(kp, ki, kd, p.tolist(), ratios, i_gains.tolist(), errors, d_gains.tolist(), overshoots)

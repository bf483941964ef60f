"""``python main.py bench soak [--minutes M]``: a long session of random operator input with recording on.

A seeded random-walk operator (:class:`RandomWalkOperator`) holds and releases the dead-man in stretches of
0.5-5 s and wanders the stick (pulled back toward the tool's start position, so the arm stays in its
workspace) for ``--minutes`` simulated minutes (default 60) of the default session (hydraulic backend,
``--world`` empty) with ``--record`` on (``--no-record``: without, for comparison). Checked: no non-finite
joint state or command, no exception. The resident set size (RSS) is sampled every ``--sample-s`` simulated
seconds (default 60), of the loop's process and of its recorder process together (also reported apart); reported:
RSS after the first sample interval and at the end, the growth between them
(goal < 10 %), the peak, the recording's size, wall time and real-time factor. Exit status 1 when a
non-finite value or an error event was seen.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from app.core.command import Frame, OperatorCommand
from app.core.config import SessionConfig
from app.core.observation import Observation
from app.session.context import TickContext
from app.session.hooks import SessionHook
from app.session.loop import Session
from drivers.base import Driver, Health, HealthState

GROWTH_GOAL = 0.10  # RSS growth after the first sample interval


def rss_bytes(pid: int | None = None) -> int:
    """The resident set size [bytes] of process ``pid`` (None: this one; Linux /proc; elsewhere this process's
    peak from getrusage, and 0 for another process)."""
    try:
        with open(f"/proc/{pid or 'self'}/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except OSError:
        if pid is not None:
            return 0
        import resource

        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


class RandomWalkOperator(Driver):
    """A seeded random operator (see the module docstring): stick steps N(0, ``step``) per poll, clipped to
    [-1, 1], with a pull of ``home_gain`` [1/m] toward the tool's start position on the linear axes."""

    name = "random_walk"

    def __init__(self, seed: int = 0, step: float = 0.05, home_gain: float = 4.0,
                 hold_s: tuple[float, float] = (0.5, 5.0)) -> None:
        self.rng = np.random.default_rng(seed)
        self.step, self.home_gain, self.hold_s = step, home_gain, hold_s
        self.stick = np.zeros(6)
        self.deadman = False
        self.presses = 0
        self._switch_s = 0.0
        self._home: np.ndarray | None = None
        self._connected = False

    def connect(self) -> None:
        self._connected = True

    def disconnect(self) -> None:
        self._connected = False

    @property
    def health(self) -> Health:
        return Health(HealthState.OK if self._connected else HealthState.DISCONNECTED)

    def poll(self, now_s: float, obs: Observation | None) -> OperatorCommand | None:
        if not self._connected:
            return None
        rng = self.rng
        if now_s >= self._switch_s:
            self.deadman = not self.deadman
            self.presses += self.deadman
            self._switch_s = now_s + rng.uniform(*self.hold_s)
        stick = self.stick + rng.normal(0.0, self.step, 6)
        if obs is not None:
            if self._home is None:
                self._home = obs.tool_position.copy()
            stick[:3] -= self.home_gain * (obs.tool_position - self._home) * self.step
        self.stick = np.clip(stick, -1.0, 1.0)
        return OperatorCommand(timestamp_s=now_s, enable=self.deadman, twist=tuple(self.stick.tolist()),
                               frame=Frame.BASE, speed_scale=0.5, source=self.name)


class Soak(SessionHook):
    """Every tick: count non-finite joint states and commands and the error events (the safety layer's
    ``nonfinite``, driver errors); every ``sample_s`` [s]: sample RSS."""

    def __init__(self, sample_s: float) -> None:
        self.sample_s = sample_s
        self.recorder_pid: int | None = None  # the recorder process, whose memory is the session's too
        self.samples: list[tuple[float, int, int]] = []  # (loop time [s], loop's RSS, recorder's RSS [bytes])
        self.nonfinite = 0
        self.error_events = 0
        self.first_nonfinite_s: float | None = None
        self._next_s = sample_s

    def after_tick(self, ctx: TickContext) -> None:
        kin = ctx.kinematics
        self.error_events += sum(e.level == "error" for e in ctx.events)
        if not (np.isfinite(kin.q_true).all() and np.isfinite(kin.qd_true).all() and np.isfinite(ctx.safety.qd).all()
                and np.isfinite(ctx.twist).all()):
            self.nonfinite += 1
            if self.first_nonfinite_s is None:
                self.first_nonfinite_s = ctx.time_s
        if ctx.time_s >= self._next_s - 1e-9:
            self.sample(ctx.time_s)
            self._next_s += self.sample_s

    def sample(self, time_s: float) -> None:
        recorder = rss_bytes(self.recorder_pid) if self.recorder_pid is not None else 0
        self.samples.append((time_s, rss_bytes(), recorder))


def soak(minutes: float, world: str = "empty", actuators: str = "hydraulic", seed: int = 0,
         sample_s: float = 60.0, record: bool = True) -> dict[str, float]:
    """Run the soak session (module docstring) and return its figures (RSS in MB); ``record=False`` runs the
    same session without a recording (to tell the recording's memory from the loop's)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "soak.rrd"
        cfg = SessionConfig(world=world, actuators=actuators, duration_s=minutes * 60.0, seed=seed,
                            record_path=path if record else None)
        hook = Soak(sample_s)
        driver = RandomWalkOperator(seed)
        wall0 = time.perf_counter()
        with Session(cfg, driver=driver, hooks=[hook]) as session:
            process = getattr(getattr(session.sink, "recorder", None), "pid", None)
            hook.recorder_pid = process
            hook.sample(0.0)
            metrics = session.run()
        wall = time.perf_counter() - wall0
        size_mb = path.stat().st_size / 1e6 if path.is_file() else 0.0
    rss = [(t, (loop + rec) / 1e6) for t, loop, rec in hook.samples]  # the session's: the loop and its recorder
    after_first = rss[1][1] if len(rss) > 1 else rss[0][1]
    final = rss[-1][1]
    parts = {}
    for i, part in ((1, "loop"), (2, "recorder")):
        first = hook.samples[1 if len(hook.samples) > 1 else 0][i] / 1e6
        parts[f"{part}_rss_after_first_mb"], parts[f"{part}_rss_final_mb"] = first, hook.samples[-1][i] / 1e6
    return {"sim_minutes": metrics["sim_time_s"] / 60.0, "wall_s": wall,
            "real_time_factor": metrics["sim_time_s"] / wall if wall > 0 else float("nan"),
            "nonfinite_ticks": hook.nonfinite, "error_events": hook.error_events,
            "deadman_presses": driver.presses, "rss_start_mb": rss[0][1], "rss_after_first_mb": after_first,
            "rss_final_mb": final, "rss_peak_mb": max(b for _, b in rss),
            "rss_growth_after_first": (final - after_first) / after_first, "recording_mb": size_mb,
            "rss_samples_mb": [round(b, 1) for _, b in rss], **parts}


def main(argv: list[str]) -> int:
    """Run the soak benchmark; prints a Markdown table and optionally writes ``--json``."""
    parser = argparse.ArgumentParser(prog="python main.py bench soak", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--minutes", type=float, default=60.0, help="simulated minutes (default 60)")
    parser.add_argument("--world", default="empty", help="task world (default empty)")
    parser.add_argument("--actuators", default="hydraulic", help="actuator backend (default hydraulic)")
    parser.add_argument("--sample-s", type=float, default=60.0, help="RSS sample period of loop time [s] "
                        "(default 60)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-record", action="store_true", help="the same session without a recording (for "
                        "comparison)")
    parser.add_argument("--json", type=Path, default=None, help="write the results as JSON")
    args = parser.parse_args(argv)
    for flag, value in (("--minutes", args.minutes), ("--sample-s", args.sample_s)):
        if not (math.isfinite(value) and value > 0):
            parser.error(f"{flag} must be a finite number > 0, got {value!r}")
    results = soak(args.minutes, args.world, args.actuators, args.seed, args.sample_s, not args.no_record)
    print("| metric | value |\n|---|---|")
    for key, value in results.items():
        shown = value if isinstance(value, list | int) else format(value, ".3f")
        print(f"| {key} | {shown} |")
    verdict = "met" if results["rss_growth_after_first"] < GROWTH_GOAL else "MISSED"
    print(f"RSS growth after the first sample: {100 * results['rss_growth_after_first']:.1f} % (goal < "
          f"{100 * GROWTH_GOAL:.0f} %: {verdict})")
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=2) + "\n")
    return 1 if results["nonfinite_ticks"] or results["error_events"] else 0

"""``python main.py bench feedback``: the cost of operator feedback.

1. Headless real-time factor of a scripted session (``--world``, default pin_place) with two
   cameras at the defaults (320x240, 10 Hz, a render process each) against the same session without
   cameras; with the CPU time [s] per simulated second of the loop and of the renderers, which bounds
   the real-time factor on an idle 2-core machine.
2. The interactive loop (paced to the wall clock, operator console in an SDL window) with two cameras:
   overrun rate (ticks whose work exceeded the 10 ms period) and late ticks, over ``--seconds``.
3. Recording size per minute of simulated time, with and without cameras, as written live and after
   the compaction at the end of a session: one minute of an operator sweeping the tool slowly back and
   forth (``--size-seconds``), at every tick and at ``--record-hz 25``.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from app.core.command import OperatorCommand
from app.core.config import CameraConfig, RecordingConfig, SessionConfig
from app.core.observation import Observation
from app.operator.hooks import build_hooks
from app.recording.repair import compact
from app.session.loop import Session
from drivers.base import Driver, Health, HealthState


class Sweep(Driver):
    """An operator holding the dead-man and sweeping the tool sideways and up and down (0.1 Hz sines)."""

    name = "sweep"

    def connect(self) -> None:
        self._on = True

    def disconnect(self) -> None:
        self._on = False

    @property
    def health(self) -> Health:
        return Health(HealthState.OK if getattr(self, "_on", False) else HealthState.DISCONNECTED)

    def poll(self, now_s: float, obs: Observation | None) -> OperatorCommand:
        w = 2 * np.pi * 0.1  # [rad/s]
        return OperatorCommand(timestamp_s=now_s, enable=True, speed_scale=0.5, source=self.name,
                               twist=(0.8 * float(np.cos(w * now_s)), 0.0, 0.5 * float(np.sin(w * now_s)), 0, 0, 0))


TWO_CAMERAS = CameraConfig(cameras="head+tool")


def _session(world: str, record: Path | None, headless: bool = True, duration_s: float = 60.0,
             driver: Driver | None = None, cameras: CameraConfig | None = None,
             recording: RecordingConfig | None = None) -> dict:
    cfg = SessionConfig(world=world, actuators="ideal", duration_s=duration_s, headless=headless, record_path=record,
                        cameras=cameras or CameraConfig(), recording=recording or RecordingConfig())
    cpu0 = time.process_time()
    with Session(cfg, driver=driver, hooks=build_hooks(cfg)) as session:
        metrics = session.run()
    metrics["loop_cpu_s"] = time.process_time() - cpu0
    return metrics


def headless(world: str, repeats: int) -> dict[str, float]:
    """Section 1."""
    out: dict[str, float] = {}
    for label, cameras in (("no_cameras", CameraConfig()), ("two_cameras", TWO_CAMERAS)):
        rtfs = []
        for _ in range(repeats):
            m = _session(world, None, cameras=cameras)
            rtfs.append(m["real_time_factor"])
        out[f"{label}_rtf_median"] = sorted(rtfs)[len(rtfs) // 2]
        out[f"{label}_sim_time_s"] = m["sim_time_s"]
        out[f"{label}_loop_cpu_per_sim_s"] = m["loop_cpu_s"] / m["sim_time_s"]
        if "cameras" in m:
            out[f"{label}_render_cpu_per_sim_s"] = m["cameras"]["render_cpu_s"] / m["sim_time_s"]
            out[f"{label}_renderer"] = m["cameras"]["renderer"]
    return out


def sizes(seconds: float, tmp: Path) -> dict[str, float]:
    """Section 3 (empty world, :class:`Sweep` operator)."""
    out: dict[str, float] = {}
    every, slow = RecordingConfig(), RecordingConfig(record_hz=25.0)
    for label, cameras, recording in (("no_cameras", CameraConfig(), every), ("no_cameras_25hz", CameraConfig(), slow),
                                      ("two_cameras", TWO_CAMERAS, every), ("two_cameras_25hz", TWO_CAMERAS, slow)):
        rrd = tmp / f"{label}.rrd"
        m = _session("empty", rrd, duration_s=seconds, driver=Sweep(), cameras=cameras, recording=recording)
        live, packed = compact(rrd)
        minutes = m["sim_time_s"] / 60.0
        out[f"{label}_MB_per_min_live"] = live / 1e6 / minutes
        out[f"{label}_MB_per_min_compacted"] = packed / 1e6 / minutes
    return out


def interactive(seconds: float, tmp: Path) -> dict[str, float]:
    """Section 2: the empty world, the :class:`Sweep` operator, recording on (SDL's dummy video driver for the
    console when there is no display)."""
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    m = _session("empty", tmp / "interactive.rrd", headless=False, duration_s=seconds, driver=Sweep(),
                 cameras=TWO_CAMERAS)
    ticks = m["control_ticks"]
    return {"interactive_ticks": ticks, "interactive_overrun_pct": 100.0 * m["overruns"] / ticks,
            "interactive_late_pct": 100.0 * m["late_ticks"] / ticks,
            "interactive_dropped_frames": m["cameras"]["dropped"],
            "interactive_tick_p99_us": m["timing_us"]["tick_p99_us"],
            "interactive_video_latency_ms_mean": 1e3 * m["cameras"]["video_latency_s"]["mean"]}


def main(argv: list[str]) -> int:
    """Run the benchmark; prints a Markdown table and optionally writes ``--json``."""
    default_world = "pin_place"
    parser = argparse.ArgumentParser(prog="python main.py bench feedback", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--world", default=default_world, help=f"task world (default {default_world})")
    parser.add_argument("--repeats", type=int, default=3, help="headless sessions per variant (default 3)")
    parser.add_argument("--seconds", type=float, default=30.0, help="interactive session length [s] (default 30)")
    parser.add_argument("--size-seconds", type=float, default=60.0,
                        help="simulated length [s] of the recording-size sessions (default 60)")
    parser.add_argument("--json", type=Path, default=None, help="write the results as JSON")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        results: dict[str, float | str] = {"world": args.world}
        results.update(headless(args.world, args.repeats))
        results.update(sizes(args.size_seconds, Path(tmp)))
        results.update(interactive(args.seconds, Path(tmp)))
    print("| metric | value |\n|---|---|")
    for key, value in results.items():
        print(f"| {key} | {value:.3f} |" if isinstance(value, float) else f"| {key} | {value} |")
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=2) + "\n")
    return 0

"""``python main.py bench cameras``: the interactive cost of the operator cameras.

A paced (real-time) pin_place session with the hydraulic backend, the scripted operator, two cameras
(``--cameras``, default head+tool at 320x240, 10 Hz), the operator console (SDL's dummy video driver when
there is no display) and recording on, for ``--duration`` simulated seconds (default 20), ``--repeats`` times.
Reported per session: the machine's load average (other processes make every wall-clock figure worse), the
share of ticks whose work overran the tick period (goal < 1 %), the tick p50/p99 [ms] (goal p99 < 10 ms), ticks
that fell behind the wall clock, captures dropped (frames still rendering) and deferred (the loop was late),
the camera hook's CPU time per tick in the loop's thread [us] (load does not inflate it), the mean render CPU
time per frame [ms] in the render processes, the loop's time per recorded video frame [ms] (handing it to the
recorder process), the encoder thread's CPU time per frame [ms] (in the recorder process), and the recording's
size [MB per simulated minute] before compaction (the session's end compacts it to about a third).
``--codec`` chooses the recorded codec (av1, h264 or jpeg) and ``--no-record``, ``--no-console`` and
``--cameras none`` take parts out for comparison. Exit status 0 always: goals are reported, not enforced.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from pathlib import Path

from app.core.config import CameraConfig, ConsoleConfig, SessionConfig
from app.operator.hooks import build_hooks
from app.session.loop import Session

OVERRUN_GOAL = 0.01  # share of ticks longer than the tick period
P99_GOAL_MS = 10.0  # tick p99 [ms]


def run_session(cameras: str, codec: str, duration_s: float, record: bool, console: bool,
                render_in: str, record_dir: Path) -> dict[str, object]:
    """One paced pin_place session; returns the figures of the module docstring."""
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
        os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
    path = record_dir / f"cameras_{codec}.rrd" if record else None
    cfg = SessionConfig(world="pin_place", actuators="hydraulic", headless=False, duration_s=duration_s,
                        record_path=path, cameras=CameraConfig(cameras=cameras, codec=codec, render_in=render_in),
                        console=ConsoleConfig(enabled=console))
    hooks = build_hooks(cfg)
    load0 = os.getloadavg()[0]
    with Session(cfg, hooks=hooks) as session:
        recorder = getattr(session.sink, "recorder", None)
        metrics = session.run()
    summary = getattr(recorder, "summary", {})  # a recorder process encodes the video: its own figures
    videos = getattr(recorder, "videos", None)  # --record-in-loop: the encoder thread is the loop's
    encoded = ((videos.encode_s, videos.frames) if videos is not None else
               (summary.get("video_encode_s", 0.0), summary.get("video_frames", 0)))
    session_load = (load0 + os.getloadavg()[0]) / 2
    ticks = max(1, int(metrics["control_ticks"]))
    timing = metrics["timing_us"]
    cams = metrics.get("cameras") or {}
    size = path.stat().st_size if path is not None and path.is_file() else 0
    sim_s = float(metrics["sim_time_s"])
    return {"cameras": cameras, "codec": codec if cameras != "none" and record else "-",
            "record": record, "console": console, "sim_time_s": sim_s,
            "overrun_fraction": metrics["overruns"] / ticks, "late_ticks": metrics["late_ticks"],
            "tick_p50_ms": timing.get("tick_p50_us", float("nan")) / 1e3,
            "tick_p99_ms": timing.get("tick_p99_us", float("nan")) / 1e3,
            "dropped": cams.get("dropped", 0), "deferred": cams.get("deferred", 0), "frames": cams.get("frames", {}),
            "camera_loop_cpu_us_per_tick": cams.get("loop_cpu_us_per_tick"), "load_average": session_load,
            "render_ms_mean": cams.get("render_ms_mean"), "handover_ms_mean": cams.get("encode_ms_mean"),
            "encoder_cpu_ms_per_frame": 1e3 * encoded[0] / encoded[1] if encoded[1] else None,
            "mb_per_min": size / 1e6 / (sim_s / 60) if sim_s > 0 else float("nan")}


def _ms(value: object) -> str:
    return f"{value:.2f}" if isinstance(value, float) else "-"


def _row(r: dict[str, object]) -> str:
    cpu = r["camera_loop_cpu_us_per_tick"]
    return (f"| {r['cameras']} | {r['codec']} | {'on' if r['console'] else 'off'} | {r['load_average']:.1f} | "
            f"{r['overrun_fraction']:.2%} | {r['tick_p50_ms']:.2f} | {r['tick_p99_ms']:.2f} | {r['late_ticks']} | "
            f"{r['dropped']} / {r['deferred']} | {f'{cpu:.0f}' if isinstance(cpu, float) else '-'} | "
            f"{_ms(r['render_ms_mean'])} | {_ms(r['handover_ms_mean'])} | {_ms(r['encoder_cpu_ms_per_frame'])} | "
            f"{r['mb_per_min']:.2f} |")


def main(argv: list[str]) -> int:
    """Run the benchmark; prints a Markdown table and optionally writes ``--json``."""
    parser = argparse.ArgumentParser(prog="python main.py bench cameras", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cameras", default="head+tool", help="camera configuration (default head+tool)")
    parser.add_argument("--codec", default="av1", choices=("av1", "h264", "jpeg"), help="recorded codec (default av1)")
    parser.add_argument("--duration", type=float, default=20.0, metavar="S", help="simulated seconds (default 20)")
    parser.add_argument("--repeats", type=int, default=1, help="sessions; each is one row (default 1)")
    parser.add_argument("--render-in", default="process", choices=("process", "loop"), help="(default process)")
    parser.add_argument("--no-record", action="store_true", help="without the recording")
    parser.add_argument("--no-console", action="store_true", help="without the operator console")
    parser.add_argument("--json", type=Path, default=None, help="write the results as JSON")
    args = parser.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(max(1, args.repeats)):
            rows.append(run_session(args.cameras, args.codec, args.duration, not args.no_record,
                                    not args.no_console, args.render_in, Path(tmp)))
    print(f"| cameras | codec | console | load | overruns (goal < {OVERRUN_GOAL:.0%}) | tick p50 [ms] | tick p99 [ms] "
          f"(goal < {P99_GOAL_MS:g}) | late ticks | dropped / deferred | camera hook CPU [us/tick] | render "
          "[ms/frame] | handover [ms/frame] | encoder CPU [ms/frame] | recording [MB/min] |\n"
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(_row(r))
    print(f"\nframes recorded per camera: {[r['frames'] for r in rows]}")
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=2) + "\n")
    return 0

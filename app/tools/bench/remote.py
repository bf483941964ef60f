"""``python main.py bench remote``: latency of remote operation on loopback, without and with two cameras.

For each case, ``python main.py serve`` runs as its own process (empty world, ideal actuators, paced to the wall
clock) and this process is the station: a sweep operator (dead-man released for 0.3 s, then held) commanding at
the server's 100 Hz for ``--seconds``. Reported, p50 and p99:

- link round trip: a clock query and its reply (Zenoh request/reply, express), every 10 ms from a second station;
- command round trip: a command published -> the first state that echoes it arrives (includes waiting for the
  server's next poll and tick, up to one 10 ms period);
- input to valve: the command's input read on the station -> the valve command it reaches on the server, end to
  end through the clock offset (the server's own figure, echoed in the state);
- video age: a frame's capture on the server -> its arrival at the station (with cameras).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from app.core.command import OperatorCommand
from app.core.observation import Observation
from app.core.remote.keys import KeySpace
from app.core.remote.messages import ClockRequest
from app.remote.link import StationLink
from app.remote.station import Station, StationConfig
from drivers.base import Driver, Health, HealthState
from drivers.remote.link import LinkSettings, query

ROOT = Path(__file__).resolve().parents[3]


class ReleasedSweep(Driver):
    """Releases the dead-man for ``release_s``, then holds it and sweeps the tool sideways (0.1 Hz)."""

    name = "sweep"

    def __init__(self, release_s: float = 0.3) -> None:
        self.release_s, self._on = release_s, False

    def connect(self) -> None:
        self._on = True

    def disconnect(self) -> None:
        self._on = False

    @property
    def health(self) -> Health:
        return Health(HealthState.OK if self._on else HealthState.DISCONNECTED)

    def poll(self, now_s: float, obs: Observation | None) -> OperatorCommand:
        held = now_s >= self.release_s
        x = 0.6 * math.sin(2 * math.pi * 0.1 * now_s) if held else 0.0
        return OperatorCommand(timestamp_s=now_s, enable=held, twist=(x, 0, 0, 0, 0, 0), source=self.name)


def _probe(link: StationLink, stop: threading.Event, out: list[float]) -> None:
    """Clock queries every 10 ms: the link's own request/reply round trip [s]."""
    while not stop.is_set():
        t0 = time.monotonic()
        if query(link.z, link.keys.clock, ClockRequest(t0).encode(), 1.0) is not None:
            out.append(time.monotonic() - t0)
        time.sleep(0.01)


def run_case(cameras: str, seconds: float, port: int) -> dict[str, object]:
    """One serve process and this station for ``seconds``; the latency figures [s]."""
    endpoint, sid = f"tcp/127.0.0.1:{port}", f"bench{os.getpid()}{port}"
    metrics_path = Path(tempfile.mkdtemp()) / "served.json"
    args = [sys.executable, "main.py", "serve", "--listen", endpoint, "--remote-session", sid, "--world", "empty",
            "--actuators", "ideal", "--duration", str(seconds + 60), "--metrics-out", str(metrics_path)]
    if cameras != "none":
        args += ["--cameras", cameras]
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy", "RERUN_ANALYTICS": "0"}
    serve = subprocess.Popen(args, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    link_rtt: list[float] = []
    try:
        cfg = StationConfig(connect=endpoint, session_id=sid, station="bench", headless=True, status_every_s=0,
                            duration_s=seconds, wait_s=60)
        station = Station(StationLink(KeySpace(sid), cfg.link, "bench"), cfg, lambda info: ReleasedSweep())
        probe = StationLink(KeySpace(sid), LinkSettings(connect=(endpoint,)), "probe")
        probe.open()
        stop = threading.Event()
        thread = threading.Thread(target=_probe, args=(probe, stop, link_rtt), daemon=True)
        thread.start()
        try:
            summary = station.run()
        finally:
            stop.set()
            thread.join(timeout=5)
            probe.close()
    finally:
        serve.send_signal(signal.SIGTERM)
        _, err = serve.communicate(timeout=60)
    served = json.loads(metrics_path.read_text()) if metrics_path.is_file() else {"error": err[-400:]}
    return {"cameras": cameras, "link_round_trip_s": _stats(link_rtt), "command_round_trip_s": summary["round_trip_s"],
            "input_to_valve_s": summary["input_to_valve_s"], "video_age_s": summary["video_age_s"],
            "frames": summary["frames"], "server_input_to_valve_s": served.get("input_to_valve_latency_s"),
            "late_ticks": served.get("late_ticks"), "control_ticks": served.get("control_ticks")}


def _stats(samples: list[float]) -> dict[str, float | None]:
    if not samples:
        return {"p50": None, "p99": None, "max": None, "n": 0}
    a = np.asarray(samples)
    return {"p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99)), "max": float(a.max()),
            "n": int(a.size)}


def _ms(stats: dict | None) -> str:
    if not stats or stats.get("p50") is None:
        return "-"
    return f"{1e3 * stats['p50']:.2f} / {1e3 * stats['p99']:.2f}"


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="python main.py bench remote", description=__doc__.split("\n")[0])
    p.add_argument("--seconds", type=float, default=20.0, help="station run per case [s] (default 20)")
    p.add_argument("--cameras", default="head+tool", help="the camera case (default head+tool)")
    p.add_argument("--port", type=int, default=17447, help="first loopback TCP port (default 17447)")
    p.add_argument("--json", type=Path, default=None, help="also write the results as JSON")
    args = p.parse_args(argv)
    results = [run_case(c, args.seconds, args.port + i) for i, c in enumerate(("none", args.cameras))]
    print(f"bench remote: loopback, empty world, ideal actuators, 100 Hz, {args.seconds:g} s per case; "
          f"p50 / p99 [ms]; {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}")
    print(f"{'cameras':<12}{'link RTT':>16}{'command RTT':>16}{'input->valve':>16}{'video age':>16}  frames")
    for r in results:
        frames = ", ".join(f"{n} {k}" for n, k in r["frames"].items()) or "-"
        print(f"{r['cameras']:<12}{_ms(r['link_round_trip_s']):>16}{_ms(r['command_round_trip_s']):>16}"
              f"{_ms(r['input_to_valve_s']):>16}{_ms(r['video_age_s']):>16}  {frames}")
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=2) + "\n")
    return 0

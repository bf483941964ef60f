"""Remote operation end to end on loopback: ``python main.py serve`` and ``python main.py station`` as real
processes over real Zenoh, with this test process as one more station where it needs to claim or watch.

A scripted station drives pin_place to success and the served command log replays it bit for bit; a killed
station stops motion at once and the next holder needs a fresh dead-man press; a second station is refused
control, an observer's e-stop latches (and only the holder may reset it), and camera frames reach a station."""

from __future__ import annotations

import json
import math
import signal
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from app.core.command import OperatorCommand
from app.core.command_log import FORMAT, VERSION, read_log
from app.core.config import SessionConfig
from app.core.remote.keys import KeySpace
from app.core.remote.state import StateMessage
from app.remote.link import StationLink
from app.session.loop import Session
from app.tools.report import read_series
from drivers.remote.link import LinkSettings
from drivers.replay import ReplayDriver
from tests.remote_rigs import free_endpoint, main_py, session_id

FAST = ("--actuators", "ideal", "--max-linear", "0.75", "--max-angular", "1.5")  # pin_place in ~12 s


def _motion_log(path: Path, seconds: float = 40.0) -> Path:
    """A command log for ``--driver replay`` on a station: 0.3 s released, then the dead-man held with a slow
    sideways sweep."""
    lines = [{"format": FORMAT, "version": VERSION, "stale_after_s": 0.25, "joints": 7}]
    for k in range(round(seconds * 100)):
        t = 0.01 * k
        cmd = {"ts": t} if k < 30 else {"ts": t, "enable": True, "twist": [0.4 * math.sin(0.5 * t), 0, 0, 0, 0, 0]}
        lines.append({"t": t, "c": cmd})
    path.write_text("\n".join(json.dumps(x) for x in lines) + "\n")
    return path


class Watcher:
    """This process as a station on the session: it reads the newest state and may claim, command, e-stop."""

    def __init__(self, endpoint: str, sid: str, name: str = "watcher") -> None:
        self.link = StationLink(KeySpace(sid), LinkSettings(connect=(endpoint,)), name)
        self.link.open()
        self.state: StateMessage | None = None
        self.seq = 0

    def wait_for(self, what: str, ok: Callable[[StateMessage], bool], timeout_s: float = 30.0,
                 each: Callable[[], None] | None = None) -> StateMessage:
        """The first state that satisfies ``ok``; ``each`` runs before every look (e.g. a command sent at 100 Hz)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if each is not None:
                each()
            box = self.link.drain()
            if box.state is not None:
                self.state = box.state
                if ok(box.state):
                    return box.state
            time.sleep(0.002 if each is None else 0.01)
        raise AssertionError(f"timed out waiting for {what}; last state: {self.state}")

    def send(self, enable: bool) -> None:
        self.seq += 1
        self.link.send_command(self.seq, OperatorCommand(timestamp_s=time.monotonic(), enable=enable,
                                                         twist=(0.3, 0, 0, 0, 0, 0) if enable else (0.0,) * 6))

    def hold(self, enable: bool, seconds: float) -> StateMessage:
        """Send ``enable`` at 100 Hz for ``seconds``; the newest state then."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.send(enable)
            time.sleep(0.01)
        return self.wait_for("a state", lambda s: True)

    def hold_until(self, what: str, ok: Callable[[StateMessage], bool], timeout_s: float = 10.0) -> StateMessage:
        """Keep the dead-man pressed (100 Hz) until a state satisfies ``ok``: a loaded machine may publish a state
        from before the first command of the press arrived, so one sample is not the answer."""
        return self.wait_for(what, ok, timeout_s, each=lambda: self.send(True))

    def close(self) -> None:
        if self.state is not None and self.state.holder == self.link.station:
            self.link.control(False)  # leave as a station does: releasing control, not lost
        self.link.close()


def _finish(proc, timeout_s: float = 30.0) -> str:
    """Wait for ``proc`` to end (SIGKILL after ``timeout_s``); its output."""
    try:
        out, _ = proc.communicate(timeout=timeout_s)
    except Exception:
        proc.kill()
        out, _ = proc.communicate()
    return out


def _serve(endpoint: str, sid: str, *args: str):
    return main_py("serve", "--listen", endpoint, "--remote-session", sid, *args)


def _station(endpoint: str, sid: str, *args: str, stdin: int | None = None):
    return main_py("station", "--connect", endpoint, "--remote-session", sid, "--headless", "--wait", "40", *args,
                   stdin=stdin)


def test_a_scripted_station_drives_pin_place_to_success_through_serve(tmp_path) -> None:
    endpoint, sid = free_endpoint(), session_id()
    metrics_path, summary_path = tmp_path / "served.json", tmp_path / "station.json"
    serve = _serve(endpoint, sid, "--world", "pin_place", *FAST, "--duration", "40", "--metrics-out", str(metrics_path))
    station = _station(endpoint, sid, "--driver", "scripted", "--summary-out", str(summary_path))
    station_out, serve_out = _finish(station, 60), _finish(serve, 30)
    assert serve.returncode == 0, serve_out
    assert station.returncode == 0, station_out
    metrics, summary = json.loads(metrics_path.read_text()), json.loads(summary_path.read_text())
    assert metrics["success"] is True and metrics["end_reason"] == "driver_finished", serve_out + station_out
    assert metrics["driver"] == "remote" and metrics["driver_counters"]["malformed"] == 0
    assert summary["end_reason"] == "server_ended" and summary["round_trip_s"]["n"] > 100
    assert 0 < summary["input_to_valve_s"]["p50"] < 0.1  # measured end to end, through the clock offset


def test_a_killed_station_stops_motion_at_once_the_next_needs_a_fresh_press_and_the_log_replays(tmp_path) -> None:
    endpoint, sid = free_endpoint(), session_id()
    metrics_path, served = tmp_path / "served.json", tmp_path / "served.rrd"
    serve = _serve(endpoint, sid, "--world", "empty", "--actuators", "ideal", "--duration", "60",
                   "--metrics-out", str(metrics_path), "--record", str(served), "--no-compact")
    station = _station(endpoint, sid, "--driver", "replay", "--replay-from", str(_motion_log(tmp_path / "m.jsonl")),
                       "--station-name", "s1")
    watcher = Watcher(endpoint, sid)
    try:
        watcher.wait_for("s1 moving the arm", lambda s: s.holder == "s1" and s.enable, 40)
        reply = watcher.link.control(True)
        assert reply is not None and reply.result == "refused" and reply.holder == "s1"
        killed_s = time.monotonic()
        station.send_signal(signal.SIGKILL)
        stopped = watcher.wait_for("motion to stop", lambda s: not s.enable, 5)
        # same machine, same monotonic clock: by the loss of s1's token or, if that is noticed later, the command
        # watchdog (0.1 s after s1's last command) and a tick or two
        assert stopped.clock_s - killed_s < 0.15
        lost = watcher.wait_for("the loss of s1", lambda s: s.holder == "", 5)
        assert lost.health == "fault" and "lost" in lost.health_message and not lost.enable
        assert watcher.link.control(True).result == "granted"
        held = watcher.hold(True, 0.5)  # the dead-man still "held" from before: no motion
        assert held.holder == "watcher" and not held.enable and not held.armed and held.health == "fault"
        watcher.hold(False, 0.1)
        moving = watcher.hold_until("a fresh press to move the arm",  # a fresh press
                                    lambda s: s.enable and s.armed and s.health == "ok")
        assert moving.holder == "watcher"
    finally:
        watcher.close()
        _finish(station, 5)
        serve.send_signal(signal.SIGTERM)
        serve_out = _finish(serve, 30)
    assert serve.returncode == 130, serve_out  # ended by the signal, cleanly
    metrics = json.loads(metrics_path.read_text())
    lost = next(e for e in metrics["remote"]["control_events"] if e["kind"] == "station_lost")
    log = read_log(served)
    after = [c for t, c in zip(log.times, log.commands, strict=True) if lost["time_s"] - 0.01 - 1e-9 <= t]
    first_press = next(i for i, c in enumerate(after) if c.enable)
    assert first_press > 50  # from the tick that saw the loss: released until the watcher's fresh press
    assert metrics["driver_counters"]["stations_lost"] == 1 and metrics["driver_counters"]["claims_refused"] >= 1

    # the command log holds what arrived when: replayed with the same settings, the same trajectory
    assert log.header["driver"] == "remote" and len(log.commands) == metrics["control_ticks"]
    cfg = SessionConfig(world="empty", driver="replay", actuators="ideal", duration_s=60.0,
                        record_path=tmp_path / "replay.rrd")
    with Session(cfg, driver=ReplayDriver(log, 7)) as session:
        replayed = session.run()
    assert replayed["control_ticks"] == metrics["control_ticks"]
    a, b = read_series(served)["/telemetry/tool/pose"], read_series(tmp_path / "replay.rrd")["/telemetry/tool/pose"]
    assert len(a[0]) > 100 and np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])  # bit for bit


def test_a_second_station_is_refused_an_observers_estop_latches_and_frames_reach_it(tmp_path) -> None:
    endpoint, sid = free_endpoint(), session_id()
    metrics_path, summary_path = tmp_path / "served.json", tmp_path / "observer.json"
    serve = _serve(endpoint, sid, "--world", "empty", "--actuators", "ideal", "--duration", "60", "--cameras",
                   "head+tool", "--camera-hz", "10", "--camera-size", "160x120", "--metrics-out", str(metrics_path))
    holder = _station(endpoint, sid, "--driver", "replay", "--replay-from", str(_motion_log(tmp_path / "m.jsonl")),
                      "--station-name", "s1", stdin=-1)
    watcher = Watcher(endpoint, sid)
    observer = None
    try:
        watcher.wait_for("s1 moving the arm", lambda s: s.holder == "s1" and s.enable, 40)
        observer = _station(endpoint, sid, "--driver", "scripted", "--station-name", "s2", "--summary-out",
                            str(summary_path), stdin=-1)
        watcher.wait_for("frames flowing", lambda s: True)
        time.sleep(3.0)  # s2 starts, claims (refused) and receives frames
        observer.stdin.write("estop\n")
        observer.stdin.flush()
        latched = watcher.wait_for("the e-stop", lambda s: s.estop, 10)
        assert not latched.enable and latched.health == "fault" and "s2" in latched.health_message
        observer.stdin.write("reset\n")  # an observer may not reset it
        observer.stdin.flush()
        time.sleep(0.5)
        still = watcher.wait_for("a state", lambda s: True)
        assert still.estop and not still.enable and still.holder == "s1"
        holder.stdin.write("reset\n")  # the holder may; its dead-man is still held: no motion without a fresh press
        holder.stdin.flush()
        reset = watcher.wait_for("the reset", lambda s: not s.estop, 10)
        time.sleep(0.5)
        after = watcher.wait_for("a state", lambda s: True)
        assert not reset.enable and not after.enable and not after.armed and after.holder == "s1"
        observer.stdin.write("quit\n")
        observer.stdin.flush()
        observer_out = _finish(observer, 20)
    finally:
        watcher.close()
        for proc in (observer, holder):
            if proc is not None and proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
                _finish(proc, 10)
        serve.send_signal(signal.SIGTERM)
        serve_out = _finish(serve, 30)
    assert "control refused: station s1 holds it" in observer_out, observer_out
    summary = json.loads(summary_path.read_text())
    assert summary["end_reason"] == "quit" and summary["commands_sent"] == 0
    assert summary["frames"]["head"] > 5 and summary["frames"]["tool"] > 5, summary  # camera frames reached it
    assert summary["video_age_s"]["p50"] is not None
    counts = json.loads(metrics_path.read_text())["driver_counters"]
    assert counts["estops"] == 1 and counts["resets_refused"] >= 1 and counts["estop_resets"] == 1, serve_out
    assert counts["claims_refused"] >= 1

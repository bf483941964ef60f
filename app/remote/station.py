"""The operator station: any driver, run unchanged on this machine, steering the simulator over the link.

Start: open the link, read the session description (``info``), estimate the clock offset, build the driver the
way a session does (a DriverContext from the description), connect it and claim control (unless observing).
Then, every poll period of the station's clock:

1. drain what arrived: the newest state and feedback, events, camera frames; the driver gets the feedback;
2. claim control when nobody holds it (a station that wants control retries; ``--observe`` never claims);
3. poll the driver, with the observation only while this station holds control *and* the server has re-armed
   (before that, the driver sees no arm, as before the first state: a scripted operator releases the dead-man);
4. publish its command stamped on the server clock (input time + offset), if this station holds control;
   publish an e-stop while the driver reports one latched (any station) and the state does not show it yet;
5. step the clock exchange, print a status line (headless) and sleep to the next period.

It ends when the simulator says it ends (its ``session_end`` event) or has been gone for 2 s, after
``duration_s``, on Ctrl-C or SIGTERM, on ``quit``, or once its driver has finished and the server has taken note.
On the way out it releases control and closes the link.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

from app.core.config import InjectionConfig
from app.core.errors import DriverError
from app.core.remote.feedback import FeedbackMessage
from app.core.remote.info import SessionDescription
from app.core.remote.keys import check_name
from app.core.remote.messages import END_EVENT
from app.core.settings import Settings, setting
from app.remote.clock import ClockSync
from app.remote.link import StationLink
from app.remote.view import StationView
from drivers.base import Driver
from drivers.remote.config import DEFAULT_ENDPOINT, endpoints
from drivers.remote.link import LinkSettings

FINISH_GRACE_S = 3.0  # [s] a finished driver's station waits this long for the server to end
SERVER_GONE_S = 2.0  # [s] a server whose token went without its end event may come back this long


@dataclass(frozen=True)
class StationConfig(Settings):
    """A station's settings (``python main.py station``); the driver's own come from its plugin."""

    TITLE = "station"
    connect: str = setting(DEFAULT_ENDPOINT, "--connect", "Zenoh endpoints of the simulator (or a zenohd router), "
                           "comma-separated", metavar="ENDPOINTS")
    listen: str = setting("", "--listen", "Zenoh endpoints this station listens on, comma-separated (default "
                          "none)", metavar="ENDPOINTS")
    session_id: str = setting("default", "--remote-session", "the served session's id (keys under hmm/ID/)",
                              metavar="ID")
    lease_s: float = setting(3.0, "--remote-lease", "the link is declared lost after this long silent", unit="s",
                             ge=0.1, le=60)
    station: str = setting("", "--station-name", "this station's name on the keys (default: station-<random>)",
                           metavar="NAME")
    observe: bool = setting(False, "--observe", "never claim control (an observer sees everything and can e-stop)")
    headless: bool = setting(False, "--headless", "no console window: print a status line instead")
    poll_hz: float | None = setting(None, "--poll-hz", "driver poll and command rate (default: the server's loop "
                                    "rate)", unit="Hz", ge=1, le=2000)
    duration_s: float | None = setting(None, "--duration", "end after this long (default: when the simulator "
                                       "ends)", unit="s", gt=0, le=1e7)
    wait_s: float = setting(10.0, "--wait", "how long to wait for the simulator at start", unit="s", gt=0,
                            le=3600)
    status_every_s: float = setting(1.0, "--status-every", "headless status line period (0: none)", unit="s",
                                    ge=0, le=3600)
    cameras: str = setting("all", "--cameras", "served cameras to show: all, none, or names joined by '+'",
                           metavar="NAMES")
    console_hz: float = setting(15.0, "--console-hz", "console redraw rate", unit="Hz", gt=0, le=240)
    summary_out: Path | None = setting(None, "--summary-out", "write the station's summary (latency, frames) "
                                       "as JSON", metavar="FILE")
    seed: int = setting(0, "--seed", "RNG seed of --inject-loss/jitter", ge=0, le=2**32 - 1)
    injection: InjectionConfig = field(default_factory=InjectionConfig)

    def __post_init__(self) -> None:
        super().__post_init__()
        check_name("--remote-session", self.session_id)
        check_name("--station-name", self.station)
        self.link  # noqa: B018 - validates the endpoints
        if self.cameras not in ("all", "none"):
            for name in self.cameras.split("+"):
                check_name("--cameras", name)

    @property
    def link(self) -> LinkSettings:
        """The Zenoh link these settings describe."""
        return LinkSettings(endpoints(self.listen), endpoints(self.connect), self.lease_s)

    def shows(self, camera: str) -> bool:
        """True when ``camera`` is among the ``--cameras`` to show."""
        return self.cameras == "all" or (self.cameras != "none" and camera in self.cameras.split("+"))


class Station:
    """One operator station (see module docstring). ``make_driver(description)`` builds the local driver."""

    def __init__(self, link: StationLink, settings: StationConfig,
                 make_driver: Callable[[SessionDescription], Driver], out: TextIO | None = None) -> None:
        self.link, self.settings, self.make_driver, self.out = link, settings, make_driver, out
        self.view = StationView()
        self.driver: Driver | None = None
        self.info: SessionDescription | None = None
        self.seq = 0
        self.end_reason = ""
        self.requests: list[str] = []  # operator requests: estop, reset, release, claim, quit
        self._estop_sent_s = -math.inf
        self._claim_s = -math.inf
        self._finished_s: float | None = None
        self._status_s = 0.0
        self._seen_server = False
        self.console = None
        self._server_gone_s: float | None = None  # station clock [s] when the server's token went

    @property
    def me(self) -> str:
        return self.settings.station

    def shows(self, camera: str) -> bool:
        """True when ``camera`` is among the ``--cameras`` to show."""
        return self.settings.shows(camera)

    @property
    def holder(self) -> str:
        """The controlling station as the newest state says ("" nobody or no state yet)."""
        return self.view.state.holder if self.view.state is not None else ""

    def start(self) -> None:
        """Open the link, read the session, synchronise the clocks, build and connect the driver, claim control."""
        self.link.open()
        self.info = self.link.fetch_info(self.settings.wait_s)
        self.clock = ClockSync(self.link.z, self.link.keys.clock)
        self.clock.synchronise(timeout_s=self.settings.wait_s)
        self.driver = self.make_driver(self.info)
        self.driver.connect()
        if not self.settings.headless:
            from app.remote.console import StationConsole

            self.console = StationConsole(self, self.info, self.driver, self.settings.console_hz)
        self.period_s = 1.0 / (self.settings.poll_hz or self.info.loop_hz)
        self.t0 = time.monotonic()
        self.wants_control = not self.settings.observe
        if self.wants_control:
            self._claim(self.t0)
        self._say(f"station {self.me}: connected to world {self.info.world} ({len(self.info.joint_names)} joints, "
                  f"cameras {', '.join(self.info.cameras) or 'none'}); clock offset {1e3 * self.clock.offset_s:+.3f} "
                  f"ms, link round trip {1e3 * self.clock.round_trip_s:.2f} ms; "
                  f"{'claiming control' if self.wants_control else 'observing'}")

    def _say(self, text: str) -> None:
        if self.out is not None:
            print(text, file=self.out, flush=True)

    def _claim(self, now: float) -> None:
        self._claim_s = now
        reply = self.link.control(True)
        if reply is not None and reply.result != "granted":
            self._say(f"control refused: station {reply.holder} holds it; observing until it is free")

    # -- one period -------------------------------------------------------------------------------------
    def step(self) -> bool:
        """One poll period (module docstring, steps 1-5); False when the station should end."""
        now = time.monotonic()
        box = self.link.drain()
        if self.link.server_up:
            self._seen_server, self._server_gone_s = True, None
        elif self._seen_server and self._server_gone_s is None:
            self._server_gone_s = now
        if self._server_gone_s is not None and now - self._server_gone_s > SERVER_GONE_S:
            self.end_reason = "server_lost"  # gone without saying so: killed, or the link is down
            return False
        for event in box.events:
            self.view.events.append(event)
            self._say(f"[{event.time_s:8.2f} s] {event.level} {event.kind}: {event.text}")
            if event.kind == END_EVENT:
                self.end_reason = "server_ended"
                return False
        for name, (frame, arrived) in box.frames.items():
            if self.settings.shows(name):
                self.view.take_frame(name, frame, self.clock.to_server(arrived))
        if box.state is not None:
            self.view.take_state(box.state, box.state_arrival_s)
        if box.feedback is not None:
            self.feedback(box.feedback)
        if not self._requests(now):
            return False
        driver, state = self.driver, self.view.state
        if self.wants_control and state is not None and not state.holder and now - self._claim_s > 0.5:
            self._claim(now)
        mine = state is not None and state.holder == self.me
        obs = state.observation() if mine and state.armed else None
        cmd = driver.poll(now - self.t0, obs)
        finished = bool(driver.finished)
        if cmd is not None and mine:
            self.seq += 1
            stamped = dataclasses.replace(cmd, timestamp_s=self.clock.to_server(self.t0 + cmd.timestamp_s))
            self.link.send_command(self.seq, stamped, finished)
            self.view.sent(self.seq, time.monotonic())
        if driver.estopped and not (state is not None and state.estop):
            self._estop(now)
        self.clock.step()
        if finished and self._finished_s is None:
            self._finished_s = now
        if self._finished_s is not None and now - self._finished_s > FINISH_GRACE_S:
            self.end_reason = "driver_finished"
            return False
        if self.console is not None and not self.console.step(now):
            self.end_reason = "console_closed"
            return False
        if self.settings.headless and self.settings.status_every_s and now - self._status_s >= \
                self.settings.status_every_s:
            self._status_s = now
            self._say(self.status_line())
        return True

    def feedback(self, message: FeedbackMessage) -> None:
        """The loop's feedback arrived: hand it to the driver (it must not block)."""
        self.view.feedback = message.feedback
        self.driver.send_feedback(message.feedback)

    def _estop(self, now: float) -> None:
        if now - self._estop_sent_s >= 0.1:  # repeated until the state shows it latched
            self._estop_sent_s = now
            self.link.send_estop(True, self.clock.to_server(now))

    def _requests(self, now: float) -> bool:
        """Operator requests typed at the station (estop, reset, release, claim, quit); False on quit."""
        requests, self.requests = self.requests, []
        for request in requests:
            if request == "estop":
                self._estop_sent_s = -math.inf
                self._estop(now)
            elif request == "reset":
                self.link.send_estop(False, self.clock.to_server(now))
            elif request == "release":
                self.wants_control = False
                self.link.control(False)
            elif request == "claim":
                self.wants_control = True
                self._claim(now)
            elif request == "quit":
                self.end_reason = "quit"
                return False
        return True

    def status_line(self) -> str:
        """One line: role, lights, limiter, task, latency, cameras."""
        state, t = self.view.state, time.monotonic() - self.t0
        if state is None:
            return f"t {t:6.1f} s  waiting for the first state"
        role = "in control" if state.holder == self.me else f"observing ({state.holder or 'nobody'} in control)"
        rt = self.view.percentiles(self.view.round_trip_s)["p50"]
        video = "  ".join(f"{n} {s.frames} frames {1e3 * s.age_s:.0f} ms old" for n, s in self.view.cameras.items())
        return (f"t {t:6.1f} s  sim {state.time_s:6.1f} s  {role}  {state.health}: {state.health_message}  "
                f"dead-man {'HELD' if state.enable else 'released'}{'  E-STOP' if state.estop else ''}  "
                f"limiter {state.limiter or 'none'}  task {state.phase or '-'} {100 * state.progress:.0f}%  "
                f"age {1e3 * state.command_age_s:.1f} ms  round trip "
                f"{'-' if rt is None else f'{1e3 * rt:.1f} ms'}" + (f"  {video}" if video else ""))

    def run(self) -> dict[str, object]:
        """Start, step until the end (see module docstring), close; returns the summary."""
        try:
            self.start()
            end_at = None if self.settings.duration_s is None else self.t0 + self.settings.duration_s
            next_s = time.monotonic()
            while self.step():
                if end_at is not None and time.monotonic() >= end_at:
                    self.end_reason = "duration"
                    break
                next_s += self.period_s
                lag = next_s - time.monotonic()
                if lag > 0:
                    time.sleep(lag)
                else:
                    next_s = time.monotonic()
        except KeyboardInterrupt:
            self.end_reason = "interrupted"
        finally:
            self.close()
        return {"station": self.me, "end_reason": self.end_reason, "commands_sent": self.seq,
                "clock_offset_s": self.clock.offset_s if hasattr(self, "clock") else None, **self.view.summary()}

    def close(self) -> None:
        """Release control, disconnect the driver, close the link (idempotent)."""
        try:
            if self.link.z is not None and self.holder == self.me:
                self.link.control(False, timeout_s=0.5)
        except DriverError:
            pass
        if self.driver is not None:
            self.driver.disconnect()
        if self.console is not None:
            self.console.close()
            self.console = None
        self.link.close()

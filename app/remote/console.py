"""The station's console: the same window as a local session's (:mod:`app.operator.console_window`), filled from
what the link delivers: the served state (command acted on, limiter, task, joints), the served feedback (both
lights), the served camera frames with their end-to-end age, and a banner line with this station's role, the
e-stop and the latency figures. F9 latches the e-stop, F10 resets it (the holder only), F11 claims or releases
control; a driver's own keys and drawing strip work as they do locally."""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from app.core.feedback import LightState
from app.core.remote.info import SessionDescription
from app.operator.console_window import CameraTile, ConsoleView, ConsoleWindow
from app.remote.view import StationView
from drivers.base import ConsoleAttachable, Driver

KEYS = {"f9": "estop", "f10": "reset", "f11": "toggle"}  # station keys -> requests


class Station(Protocol):
    """What the console needs of its station (:class:`app.remote.station.Station`)."""

    me: str
    holder: str
    view: StationView
    requests: list[str]

    def shows(self, camera: str) -> bool:
        """True when ``camera`` is among those to show."""


class StationConsole:
    """The console of ``station`` (see module docstring), redrawn at ``refresh_hz`` [Hz]."""

    def __init__(self, station: Station, info: SessionDescription, driver: Driver, refresh_hz: float) -> None:
        self.station, self.every_s = station, 1.0 / refresh_hz
        names = tuple(n for n in info.cameras if station.shows(n))
        attach = driver.attach_surface if isinstance(driver, ConsoleAttachable) else None
        self.window = ConsoleWindow(names, info.joint_names, np.array(info.lower), np.array(info.upper),
                                    tuple(driver.console_keys), driver.on_console_keys, attach,
                                    caption=f"hmm teleop: station {station.me}")
        self._n = len(info.joint_names)
        self._last_s = -math.inf
        self._down: set[str] = set()

    def _station_keys(self) -> None:
        pg = self.window._pg
        pressed = pg.key.get_pressed()
        for name, request in KEYS.items():
            down = bool(pressed[pg.key.key_code(name)])
            if down and name not in self._down:
                mine = self.station.holder == self.station.me
                self.station.requests.append(("release" if mine else "claim") if request == "toggle" else request)
            (self._down.add if down else self._down.discard)(name)

    def step(self, now_s: float) -> bool:
        """Handle the window and redraw when due; False when the operator closed it."""
        if self.window.pump():
            return False
        self._station_keys()
        if now_s - self._last_s >= self.every_s:
            self._last_s = now_s
            self.window.draw(self.view())
        return True

    def view(self) -> ConsoleView:
        """What the window shows now."""
        st, v = self.station, self.station.view
        s, fb = v.state, v.feedback
        lights = (fb.interface, fb.manipulator) if fb is not None else (LightState(), LightState())
        tiles = tuple(CameraTile(n, c.jpeg, c.time_s, c.age_s) for n, c in v.cameras.items())
        rt, lat = v.percentiles(v.round_trip_s)["p50"], v.percentiles(v.input_to_valve_s)["p50"]
        ms = lambda x: "-" if x is None else f"{1e3 * x:.1f} ms"  # noqa: E731
        if s is None:
            return ConsoleView(0.0, *lights, "twist", "base", 1.0, "hold", False, "", 0.0, "waiting for the "
                               "simulator", 0.0, False, np.zeros(self._n), tiles, f"station {st.me}: connecting")
        role = "in control" if s.holder == st.me else f"observing ({s.holder or 'nobody'} in control; F11 claims)"
        banner = (f"station {st.me}: {role}{'   E-STOP (F10 resets)' if s.estop else ''}"
                  f"{'' if s.armed or s.holder != st.me else '   release the dead-man to arm'}"
                  f"   round trip {ms(rt)}   input to valve {ms(lat)}")
        return ConsoleView(s.time_s, *lights, s.mode, s.frame, s.speed_scale, s.gripper, s.enable, s.limiter,
                           s.severity, s.phase, s.progress, s.success, np.array(s.q), tiles, banner)

    def close(self) -> None:
        self.window.close()

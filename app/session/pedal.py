"""A second-device dead-man around any driver (``--pedal``, ``--pedal-mode``, ``--pedal-watchdog``).

:class:`PedalDriver` decorates the operator's driver before the session connects it (and before any injected
link, which delays both): every command's ``enable`` becomes the pedal AND the driver's own dead-man (``and``),
or the pedal alone (``replace``: e.g. the master arm or a phone actuated by foot). The pedal follows the master
arm's rules:

- fresh press: after connecting and after every fault the pedal must be seen released before a press enables;
- watchdog: a pedal that cannot be read (joystick unplugged, no console delivering its key) keeps its last state
  up to ``watchdog_s`` [s], then the pedal faults (no motion, health FAULT, ``pedal_watchdog_trips`` counted).

A pedal change reaches the loop at once: when the driver has nothing new, its last command is sent again with the
new ``enable`` (same timestamp, so the staleness rule still applies). The rest of the Driver contract is forwarded;
the pedal's state is recorded under ``/input/<driver>/pedal_*``.
"""

from __future__ import annotations

from dataclasses import replace

from app.core.aids_config import AidsConfig
from app.core.command import OperatorCommand
from app.core.errors import ConfigError
from app.core.feedback import Feedback
from app.core.observation import Observation
from drivers.base import Driver, Health, HealthState
from drivers.pedal import PedalSource, make_source


class PedalDriver(Driver):
    """``inner`` with a pedal dead-man from ``source`` (module docstring).

    Args:
        inner: the operator's driver; source: the pedal; mode: ``and`` or ``replace``; watchdog_s: [s], > 0.
    """

    def __init__(self, inner: Driver, source: PedalSource, mode: str = "and", watchdog_s: float = 0.2) -> None:
        if mode not in ("and", "replace") or not watchdog_s > 0:
            raise ConfigError(f"pedal: mode must be 'and' or 'replace' and watchdog_s > 0 [s], got {mode!r}, "
                              f"{watchdog_s!r}")
        self.inner, self.source, self.mode, self.watchdog_s = inner, source, mode, watchdog_s
        self.name, self.stale_after_s = inner.name, inner.stale_after_s
        self.console_keys = tuple(dict.fromkeys((*inner.console_keys, *source.console_keys)))
        self._reset(-float("inf"))
        self.trips = 0

    def _reset(self, now_s: float) -> None:
        self._now = self._read_s = now_s
        self._pressed = self._armed = False
        self._fault = "not connected"
        self._last: OperatorCommand | None = None
        self._sent: bool | None = None

    # -- the Driver contract, forwarded ---------------------------------------------------------------------
    def connect(self) -> None:
        self.source.open()
        try:
            self.inner.connect()
        except BaseException:
            self.source.close()
            raise
        self._reset(-float("inf"))
        self._fault = ""

    def disconnect(self) -> None:
        try:
            self.inner.disconnect()
        finally:
            self.source.close()
            self._fault = "not connected"

    @property
    def health(self) -> Health:
        inner = self.inner.health
        if inner.state is HealthState.OK and self._fault:
            return Health(HealthState.FAULT, f"{self.source.description}: {self._fault}")
        return inner

    @property
    def finished(self) -> bool:
        return self.inner.finished

    @property
    def estopped(self) -> bool:
        return self.inner.estopped

    def raw_state(self) -> dict[str, float]:
        return {**self.inner.raw_state(), "pedal_pressed": float(self._pressed), "pedal_armed": float(self._armed)}

    def counters(self) -> dict[str, int]:
        return {**self.inner.counters(), "pedal_watchdog_trips": self.trips}

    def send_feedback(self, feedback: Feedback) -> None:
        self.inner.send_feedback(feedback)

    def on_console_keys(self, pressed: frozenset[str]) -> None:
        self.source.on_keys(pressed, self._now)
        self.inner.on_console_keys(pressed & frozenset(self.inner.console_keys))

    # -- the pedal ------------------------------------------------------------------------------------------
    def pedal(self, now_s: float) -> bool:
        """Read the pedal at loop time ``now_s`` [s]: True when it enables (pressed, armed, no fault)."""
        if self._read_s == -float("inf"):
            self._read_s = now_s  # the watchdog starts counting at the first poll after connecting
        self._now = now_s
        reading = self.source.read(now_s)
        if reading is not None:
            self._pressed, self._read_s = reading
        silence = now_s - self._read_s
        if silence > self.watchdog_s:
            if not self._fault:
                self.trips += 1
            self._fault = f"unreadable for {1e3 * silence:.0f} ms (watchdog {1e3 * self.watchdog_s:.0f} ms)"
            self._armed = False
            return False
        self._fault = ""
        self._armed = self._armed or not self._pressed  # a fresh press after connecting or a fault
        return self._pressed and self._armed

    def poll(self, now_s: float, obs: Observation | None) -> OperatorCommand | None:
        pedal = self.pedal(now_s)
        cmd = self.inner.poll(now_s, obs)
        if cmd is not None:
            self._last = cmd
        elif self._last is None or pedal == self._sent:
            return None
        else:
            cmd = self._last  # the pedal changed: resend the newest command with it
        self._sent = pedal
        enable = pedal and cmd.enable if self.mode == "and" else pedal
        return cmd if enable == cmd.enable else replace(cmd, enable=enable)


def with_pedal(driver: Driver, aids: AidsConfig) -> PedalDriver | None:
    """``driver`` with the pedal ``aids`` names (``--pedal``), or None when there is none."""
    if not aids.pedal:
        return None
    return PedalDriver(driver, make_source(aids.pedal), aids.pedal_mode, aids.pedal_watchdog_s)

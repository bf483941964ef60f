"""The input gate: how the loop gets its command from the driver each tick.

Every ``poll_every``-th tick the gate polls the driver. The newest valid command is kept until a newer one
arrives or it goes stale (older than the driver's ``stale_after_s``): then, and whenever there is none, the
loop acts on the stop command. What went wrong is counted, and logged as an event:

- ``rejected_commands``: the driver raised :class:`~app.core.errors.CommandError` (an invalid command) or
  returned something that is not an :class:`~app.core.command.OperatorCommand`;
- ``driver_errors``: the driver raised anything else, including :class:`~app.core.errors.DriverError` from a
  device that dropped out (the interface light shows it as a fault);
- ``missing_commands``: a poll returned nothing new.

A failed poll also forgets the kept command, so a faulty driver never keeps the arm moving.
"""

from __future__ import annotations

from collections.abc import Callable

from app.core.command import OperatorCommand, stop_command
from app.core.errors import CommandError
from app.core.observation import Observation
from drivers.base import Driver

EventSink = Callable[[str, str, str], None]  # (kind, text, level)


class CommandGate:
    """Poll-rate divider, staleness rule and counting between a driver and the loop (module docstring)."""

    def __init__(self, driver: Driver, poll_every: int, event: EventSink) -> None:
        self.driver, self.poll_every, self.event = driver, max(1, poll_every), event
        self.rejected_commands = self.missing_commands = self.driver_errors = 0
        self.input_latency_s = 0.0  # [s] input read -> command used, of the newest command
        self._last: OperatorCommand | None = None

    def command(self, tick: int, time_s: float, obs: Observation | None) -> OperatorCommand:
        """The command to act on at tick ``tick`` (loop time ``time_s`` [s]); polls on every ``poll_every``-th."""
        if tick % self.poll_every == 0:
            self._poll(time_s, obs)
        cmd = self._last
        if cmd is None or time_s - cmd.timestamp_s > self.driver.stale_after_s:
            return stop_command(time_s)
        return cmd

    def _poll(self, time_s: float, obs: Observation | None) -> None:
        try:
            cmd = self.driver.poll(time_s, obs)
        except CommandError as exc:  # an invalid command was rejected
            self.reject(str(exc))
            cmd = None
        except Exception as exc:  # a faulty driver must never stop the loop; it is counted and logged
            self.fault(exc)
            cmd = None
        if cmd is None:
            self.missing_commands += 1
        elif not isinstance(cmd, OperatorCommand):
            self.reject(f"driver returned {type(cmd).__name__}, not OperatorCommand")
        else:
            self._last = cmd
            self.input_latency_s = time_s - cmd.timestamp_s

    def reject(self, why: str) -> None:
        """Count a rejected command and forget the kept one."""
        self.rejected_commands += 1
        self.event("rejected_command", why, "warn")
        self._last = None

    def fault(self, exc: Exception) -> None:
        """Count a driver error (raised by poll, send_feedback or a console key handler); forget the kept command."""
        self.driver_errors += 1
        self.event("driver_error", f"{type(exc).__name__}: {exc}", "error")
        self._last = None

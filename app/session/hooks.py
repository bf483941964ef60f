"""Session hooks: per-tick observers (cameras, console, review layout, command log, clean stop, ...), so
features attach to the loop without editing its body.

Order is explicit: the loop runs its own stages (poll, resolve, actuate, physics, sensing with the task
stage, status lights and driver feedback), then calls the hooks in the order of the list it was given,
then writes the tick's telemetry. ``app.operator.hooks.build_hooks`` documents the order the CLI uses.

A hook never advances time, never reads operator input and never sees the Session: it gets a
:class:`~app.session.context.SessionInfo` in ``on_start`` and a frozen
:class:`~app.session.context.TickContext` after each tick, logs through their sink and ends the session
with ``ctx.request_stop(reason)``.
"""

from __future__ import annotations

from app.session.context import SessionInfo, TickContext


class SessionHook:
    """Base class of loop hooks; every method is optional."""

    def on_start(self, info: SessionInfo) -> None:
        """Called once after the session is built and the driver connected, before the first tick."""

    def after_tick(self, ctx: TickContext) -> None:
        """Called after each control tick (after sensing, lights and feedback; before the telemetry row)."""

    def metrics(self) -> dict[str, object]:
        """Entries merged into the session's metrics dictionary."""
        return {}

    def on_close(self) -> None:
        """Called once when the session closes (the sink still accepts logs)."""

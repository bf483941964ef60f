"""Clean ends on SIGINT and SIGTERM: the session stops at the end of the current tick, so its metrics file
and the recording's footer are written as after a normal end (``end_reason`` "interrupted").

:func:`install` replaces both handlers; the first signal only raises a flag that :class:`StopHook`
turns into ``request_stop`` right after the tick, so no tick is cut in half. A second signal raises
``KeyboardInterrupt`` at once (``Session.run`` ends on it too), for a loop that is stuck. SIGKILL cannot be caught:
``python main.py repair FILE`` makes such a recording whole (see app/recording/repair.py).
"""

from __future__ import annotations

import signal
from types import FrameType

from app.session.context import SessionInfo, TickContext
from app.session.hooks import SessionHook


class StopHook(SessionHook):
    """Ends the session after the tick in which a stop was requested (by :func:`install`'s handler)."""

    def __init__(self) -> None:
        self.requested: str | None = None  # name of the signal that asked to stop
        self.running = False

    def on_start(self, info: SessionInfo) -> None:
        self.running = True

    def after_tick(self, ctx: TickContext) -> None:
        if self.requested is not None:
            ctx.request_stop(f"{self.requested} received: ending the session cleanly")

    def on_close(self) -> None:
        self.running = False

    def metrics(self) -> dict[str, object]:
        return {"stop_signal": self.requested}


def install(hook: StopHook) -> dict[int, object]:
    """Route SIGINT and SIGTERM to ``hook``; returns the previous handlers (for :func:`restore`)."""

    def handler(signum: int, frame: FrameType | None) -> None:
        name = signal.Signals(signum).name
        if hook.requested is not None or not hook.running:
            raise KeyboardInterrupt(name)  # second signal, or no session ticking: stop right here
        hook.requested = name

    return {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}


def restore(previous: dict[int, object]) -> None:
    """Put back the handlers :func:`install` replaced."""
    for sig, old in previous.items():
        signal.signal(sig, old)

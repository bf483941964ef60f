"""The operator console (interactive sessions): one pygame window with what the seed's operator had.

Top: the camera views (newest frame each camera delivered, after ``--video-delay``). Below: the interface
light (Table 2) and the manipulator light (Table 3) with their state and reason; mode, frame, speed scale
and gripper of the command the loop acts on; which safety limiter acts and how hard; the task status;
one bar per joint showing where it sits in its range (red within ``warn_fraction`` of a limit). The
bottom strip belongs to a driver that draws its own help (the keyboard driver: its keys are typed into
this window) through ``attach_surface(surface)`` (:class:`~drivers.base.ConsoleAttachable`).

Console keys: a driver that declares ``console_keys`` (an interface without buttons of its own, e.g. a phone
app that streams only its orientation) gets, every tick, the subset of those keys held in this window
(tracked from the key events, so nothing stays held when the window loses focus). A driver that reads the
pygame event queue itself (the keyboard driver) declares none, and then the console leaves key events queued.

The window redraws at ``refresh_hz`` (not every tick) so it costs the loop little; closing it ends the
session cleanly (``request_stop``). Headless sessions build no console: the same state is in the recording.
The window itself is :mod:`app.operator.console_window` (a remote station draws the same one).
"""

from __future__ import annotations

from app.core.errors import ConfigError
from app.operator.cameras.hook import CameraHook
from app.operator.console_window import BG, STATUS_W, TILE, CameraTile, ConsoleLayout, ConsoleView, ConsoleWindow
from app.session.context import SessionInfo, TickContext
from app.session.hooks import SessionHook

__all__ = ["BG", "STATUS_W", "TILE", "ConsoleHook", "ConsoleLayout"]


class ConsoleHook(SessionHook):
    """The pygame console of a local session (see module docstring).

    Args:
        cameras: the session's camera hook (None: no camera views).
        refresh_hz: redraw rate [Hz] of wall time (interactive sessions run in real time).
        warn_fraction: a joint closer than this fraction of its range to a limit is drawn red.
    """

    def __init__(self, cameras: CameraHook | None = None, refresh_hz: float = 15.0,
                 warn_fraction: float = 0.1) -> None:
        if not refresh_hz > 0 or not 0 < warn_fraction < 0.5:
            raise ConfigError(f"console: need refresh_hz > 0 [Hz] and 0 < warn_fraction < 0.5, got {refresh_hz}, "
                              f"{warn_fraction}")
        self.cameras = cameras
        self.every_s, self.warn_fraction = 1.0 / refresh_hz, warn_fraction
        self.window: ConsoleWindow | None = None

    def on_start(self, info: SessionInfo) -> None:
        names = tuple(self.cameras.settings.names) if self.cameras is not None else ()
        c = info.console
        self.window = ConsoleWindow(names, info.joint_names, info.lower, info.upper, c.keys, c.on_keys,
                                    c.attach_surface, self.warn_fraction)
        self._last_draw_s = -float("inf")

    @property
    def screen(self) -> object:
        return self.window.screen

    @property
    def layout(self) -> ConsoleLayout:
        return self.window.layout

    @property
    def _status_y(self) -> int:
        return self.window.status_y

    @property
    def redraws(self) -> int:
        return self.window.redraws if self.window is not None else 0

    def after_tick(self, ctx: TickContext) -> None:
        if self.window.pump():
            ctx.request_stop("console window closed")
        if ctx.time_s - self._last_draw_s >= self.every_s - 1e-9:
            self._last_draw_s = ctx.time_s
            self.draw(ctx)

    def draw(self, tick: TickContext) -> None:
        """Redraw the whole console for ``tick``."""
        cmd, shown = tick.command, self.cameras.latest if self.cameras is not None else {}
        tiles = tuple(CameraTile(name, jpeg, t, tick.time_s - t) for name, (jpeg, t) in shown.items())
        self.window.draw(ConsoleView(
            tick.time_s, tick.feedback.interface, tick.feedback.manipulator, cmd.mode.value, cmd.frame.value,
            cmd.speed_scale, cmd.gripper.value, cmd.enable, tick.safety.limiter, tick.safety.severity,
            tick.task.phase, tick.task.progress, tick.task.success, tick.observation.q, tiles))

    def metrics(self) -> dict[str, object]:
        return {"console_redraws": self.redraws}

    def on_close(self) -> None:
        if self.window is not None:
            self.window.close()

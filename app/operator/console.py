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

Operator aids (docs/operator-aids.md) come from two modules this one calls: :mod:`app.operator.aid_view` (the
ghost arm over the camera tiles, the aids' status line, the V key toggling the fixture) and
:mod:`app.operator.stereo_view` (a stereo pair side by side or as an anaglyph).

The window redraws at ``refresh_hz`` (not every tick) so it costs the loop little; closing it ends the
session cleanly (``request_stop``). Headless sessions build no console: the same state is in the recording.
"""

from __future__ import annotations

import cv2
import numpy as np

from app.core.errors import ConfigError
from app.operator.aid_view import AidPanel
from app.operator.cameras.hook import CameraHook
from app.operator.console_window import (
    BARS_W,
    BG,
    DIM,
    DRIVER_STRIP_H,
    FG,
    LINE_H,
    ROW_H,
    STATUS_W,
    WARN,
    ConsoleLayout,
    TextPainter,
    open_pygame,
)
from app.operator.stereo_view import StereoView
from app.session.context import SessionInfo, TickContext
from app.session.hooks import SessionHook
from app.session.predict import PredictiveDisplay


class ConsoleHook(SessionHook, TextPainter):
    """The pygame console (see module docstring).

    Args:
        cameras: the session's camera hook (None: no camera views).
        refresh_hz: redraw rate [Hz] of wall time (interactive sessions run in real time).
        warn_fraction: a joint closer than this fraction of its range to a limit is drawn red.
        ghost: the predictive display to draw (None: none); stereo_view: how a stereo pair is shown.
    """

    def __init__(self, cameras: CameraHook | None = None, refresh_hz: float = 15.0,
                 warn_fraction: float = 0.1, ghost: PredictiveDisplay | None = None,
                 stereo_view: str = "side-by-side") -> None:
        if not refresh_hz > 0 or not 0 < warn_fraction < 0.5:
            raise ConfigError(f"console: need refresh_hz > 0 [Hz] and 0 < warn_fraction < 0.5, got {refresh_hz}, "
                              f"{warn_fraction}")
        self.cameras = cameras
        self.every_s, self.warn_fraction = 1.0 / refresh_hz, warn_fraction
        self.redraws = 0
        self.held: frozenset[str] = frozenset()  # console keys held now
        self.aids, self.stereo = AidPanel(ghost), StereoView(stereo_view)
        self._pg = None

    def on_start(self, info: SessionInfo) -> None:
        self._pg = pygame = open_pygame()
        n_cams = len(self.cameras.settings.names) if self.cameras is not None else 0
        console = info.console
        self.layout = ConsoleLayout.fit(n_cams, len(info.joint_names), strip=console.attach_surface is not None)
        self._status_y = self.layout.status_y
        width, height = self.layout.width, self.layout.height
        self.screen = pygame.display.set_mode((width, height))
        pygame.display.set_caption("hmm teleop: operator console")
        self.font = pygame.font.Font(None, 22)
        self._tiles: dict[str, tuple[float, object]] = {}
        self._glyphs: dict[tuple[str, tuple[int, int, int]], object] = {}
        self._last_draw_s = -np.inf
        self.joint_names, self.lower, self.upper = info.joint_names, info.lower, info.upper
        if console.attach_surface is not None:
            console.attach_surface(self.screen.subsurface((0, height - DRIVER_STRIP_H, width, DRIVER_STRIP_H)))
        self._keys, self._on_keys = frozenset(console.keys), console.on_keys
        self.aids.start(console.toggle_aid)
        self._tick: TickContext | None = None

    def after_tick(self, ctx: TickContext) -> None:
        pg = self._pg
        for _ in pg.event.get(pg.QUIT):  # only QUIT (and key events a driver asked for): the rest stay queued
            ctx.request_stop("console window closed")
        if self._keys:
            self._read_keys()
            self._on_keys(self.held)
        self.aids.keys(self.aids.held_keys(pg))
        self._tick = ctx
        if ctx.time_s - self._last_draw_s >= self.every_s - 1e-9:
            self._last_draw_s = ctx.time_s
            self.draw(ctx)

    def _read_keys(self) -> None:
        """Update ``held`` from the key and focus events since the last tick."""
        pg, held = self._pg, set(self.held)
        for event in pg.event.get((pg.KEYDOWN, pg.KEYUP, pg.WINDOWFOCUSLOST)):
            if event.type == pg.WINDOWFOCUSLOST:
                held.clear()  # the key-up events go to another window: nothing counts as held any more
                continue
            name = pg.key.name(event.key)
            if name in self._keys:
                (held.add if event.type == pg.KEYDOWN else held.discard)(name)
        self.held = frozenset(held)

    # -- drawing ------------------------------------------------------------------------------------------
    def _camera_tiles(self) -> None:
        pg, size = self._pg, self.layout.tile
        names = self.cameras.settings.names if self.cameras is not None else ()
        x0 = self.layout.tiles_x
        stereo = self.stereo.draw(pg, self.screen, names, self.cameras.latest, size, x0) if names else ()
        for i, name in enumerate(names):
            if name in stereo:
                continue
            rect = pg.Rect(x0 + i * size[0], 0, *size)
            shown = self.cameras.latest.get(name)
            if shown is None:
                pg.draw.rect(self.screen, (0, 0, 0), rect)
                self._label(f"{name}: waiting for the first frame", (rect.x + 8, rect.y + 8), DIM)
                continue
            jpeg, t = shown
            cached = self._tiles.get(name)
            if cached is None or cached[0] != t:  # decode only frames not drawn yet
                rgb = self.cameras.latest_rgb.get(name)
                if rgb is not None and rgb[1] == t:  # the render sent RGB too (recorded as video): no decode
                    surf = pg.image.frombuffer(rgb[0].tobytes(), (rgb[0].shape[1], rgb[0].shape[0]), "RGB")
                else:
                    bgr = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)  # (H, W, 3) uint8
                    surf = pg.image.frombuffer(bgr.tobytes(), (bgr.shape[1], bgr.shape[0]), "BGR")
                cached = (t, pg.transform.smoothscale(surf, size) if surf.get_size() != size else surf)
                self._tiles[name] = cached
            self.screen.blit(cached[1], rect)
            self.aids.draw_ghost(pg, self.screen, rect, self.cameras.views.get(name))
            self._label(f"{name}  {1e3 * (self._tick.time_s - t):.0f} ms old", (rect.x + 8, rect.y + 6))

    def draw(self, tick: TickContext) -> None:
        """Redraw the whole console for ``tick``: status lines in the left column, joint bars in the right."""
        pg, cmd, lay = self._pg, tick.command, self.layout
        self.screen.fill(BG, (0, 0, lay.width, lay.height - lay.strip_h))
        self._camera_tiles()
        x, y = 10, lay.status_y
        self._light(tick.feedback.interface, "interface", x, y)
        self._light(tick.feedback.manipulator, "manipulator", x, y + 46)
        y += 2 * 46
        self._text(f"mode {cmd.mode.value}   frame {cmd.frame.value}   speed {cmd.speed_scale:.2f}", (x, y))
        self._text(f"gripper {cmd.gripper.value}   dead-man {'HELD' if cmd.enable else 'released'}", (x, y + LINE_H))
        limiter = tick.safety.limiter
        self._text(f"limiter: {limiter or 'none'}" + (f" (severity {tick.safety.severity:.2f})" if limiter else ""),
                   (x, y + 2 * LINE_H), WARN if limiter else FG)
        status = tick.task
        self._text(f"task: {status.phase or '-'}   progress {100 * status.progress:.0f}%"
                   f"{'   SUCCESS' if status.success else ''}   t = {tick.time_s:.1f} s", (x, y + 3 * LINE_H))
        bar_y = y + 4 * LINE_H + 4
        pg.draw.rect(self.screen, DIM, (x, bar_y, STATUS_W - 40, 10), 1)
        pg.draw.rect(self.screen, (80, 160, 255), (x, bar_y, int((STATUS_W - 40) * np.clip(status.progress, 0, 1)), 10))
        aids, ghost = self.aids.status(tick)
        self._text(aids, (x, bar_y + 16))
        self._joint_bars(tick.observation.q, lay.bars_x, lay.status_y)
        if ghost:
            self._text(ghost, (lay.bars_x, lay.status_y + ROW_H * len(self.joint_names) + 8), width=BARS_W - 20)
        pg.display.flip()
        self.redraws += 1

    def metrics(self) -> dict[str, object]:
        return {"console_redraws": self.redraws}

    def on_close(self) -> None:
        if self._pg is not None:
            self._pg.display.quit()
            self._pg = None

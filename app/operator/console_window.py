"""The operator console's window: draws a :class:`ConsoleView` (what the seed's operator had), knows nothing of
sessions. The local session's :class:`~app.operator.console.ConsoleHook` and the remote station
(:mod:`app.remote.console`) fill the view from what each has; the layout is described in app/operator/console.py.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from app.core.errors import ConfigError
from app.core.feedback import LightState

BG, FG, DIM, WARN = (22, 24, 30), (230, 230, 230), (90, 95, 105), (230, 60, 50)
LABEL_BG = (0, 0, 0, 170)  # behind text drawn over a camera picture (readable on sky and floor alike)
TILE = (320, 240)  # [px] the smallest camera tile on screen (4:3)
DRIVER_STRIP_H = 120  # [px] height of the strip a driver may draw into
STATUS_W, BARS_W = 380, 340  # [px] the status column (lights, command, limiter, task) and the joint bars
LINE_H, ROW_H = 24, 18  # [px] a status line, a joint bar row


def open_pygame() -> object:
    """pygame with its display and fonts up, for a console window; ConfigError (with the flags to use) when
    there is no display (SDL's dummy driver counts as one)."""
    if os.environ.get("SDL_VIDEODRIVER") != "dummy" and not (os.environ.get("DISPLAY")
                                                              or os.environ.get("WAYLAND_DISPLAY")):
        raise ConfigError("the operator console needs a display; run with --headless (no console) or --no-console")
    import pygame

    pygame.display.init()
    pygame.font.init()
    return pygame


@dataclass(frozen=True)
class ConsoleLayout:
    """Where everything sits [px]: camera tiles across the whole width (4:3, as large as the width allows up to
    640 x 480), then the status column at the left and the joint bars at the right, then the driver's strip.

    Attributes:
        width, height: the window.
        tile: one camera tile (w, h); tiles_x: x of the first tile (the row is centred).
        status_y: top of the status area; bars_x: left of the joint bars; strip_h: the driver's strip (0: none).
    """

    width: int
    height: int
    tile: tuple[int, int]
    tiles_x: int
    status_y: int
    bars_x: int
    strip_h: int

    @classmethod
    def fit(cls, n_cams: int, n_joints: int, strip: bool) -> ConsoleLayout:
        """The layout for ``n_cams`` camera tiles, ``n_joints`` joint bars and a driver strip or not."""
        width = max(STATUS_W + BARS_W + 20, TILE[0] * n_cams)
        tile_w = min(640, width // n_cams) // 4 * 4 if n_cams else 0  # a multiple of 4: exactly 4:3
        tile = (tile_w, tile_w * 3 // 4)
        status_h = max(2 * 46 + 5 * LINE_H, ROW_H * n_joints) + 20
        status_y = tile[1] + 10
        strip_h = DRIVER_STRIP_H if strip else 0
        return cls(width, status_y + status_h + strip_h, tile, (width - n_cams * tile_w) // 2, status_y,
                   width - BARS_W, strip_h)


@dataclass(frozen=True)
class CameraTile:
    """One camera's newest frame: JPEG (b"" none yet), capture time [s] (its identity) and age [s] when shown."""

    name: str
    jpeg: bytes = b""
    time_s: float = 0.0
    age_s: float = 0.0


@dataclass(frozen=True, eq=False)
class ConsoleView:
    """One redraw: the lights, the command the loop acts on, the limiter, the task, the joints [rad] (n,), the
    camera tiles, and an optional ``banner`` line (a remote station's role and link)."""

    time_s: float
    interface: LightState
    manipulator: LightState
    mode: str
    frame: str
    speed_scale: float
    gripper: str
    enable: bool
    limiter: str
    severity: float
    phase: str
    progress: float
    success: bool
    q: np.ndarray
    cameras: tuple[CameraTile, ...] = ()
    banner: str = ""


class TextPainter:
    """Drawing shared by the console windows (text, lights, joint bars): needs ``screen``, ``font``, ``_glyphs``
    (a dict), ``_pg``, ``joint_names``, ``lower``/``upper`` [rad] (n,) and ``warn_fraction``."""

    def _glyph(self, text: str, colour: tuple[int, int, int]) -> object:
        key = (text, colour)
        surf = self._glyphs.get(key)
        if surf is None:  # most labels repeat from one redraw to the next: render each once
            if len(self._glyphs) > 512:
                self._glyphs.clear()
            surf = self._glyphs[key] = self.font.render(text, True, colour)
        return surf

    def _fit(self, text: str, width: int) -> str:
        """``text`` cut (with "...") to at most ``width`` [px] in the console font."""
        if self.font.size(text)[0] <= width:
            return text
        while text and self.font.size(text + "...")[0] > width:
            text = text[:-1]
        return text + "..."

    def _text(self, text: str, pos: tuple[int, int], colour: tuple[int, int, int] = FG,
              width: int = STATUS_W - 20) -> None:
        """Draw one line at ``pos``, cut to ``width`` [px] so it never runs into the next column."""
        self.screen.blit(self._glyph(self._fit(text, width), colour), pos)

    def _label(self, text: str, pos: tuple[int, int], colour: tuple[int, int, int] = FG) -> None:
        """Text over a camera picture, on a dark translucent box."""
        surf = self._glyph(text, colour)
        box = self._pg.Surface((surf.get_width() + 8, surf.get_height() + 4), self._pg.SRCALPHA)
        box.fill(LABEL_BG)
        self.screen.blit(box, (pos[0] - 4, pos[1] - 2))
        self.screen.blit(surf, pos)

    def _light(self, light: LightState, label: str, x: int, y: int) -> None:
        self._pg.draw.circle(self.screen, light.rgb, (x + 16, y + 16), 14)
        self._text(f"{label}: {light.state} ({light.colour})", (x + 40, y + 2), width=STATUS_W - 60)
        if light.reason:
            self._text(light.reason, (x + 40, y + 20), DIM, width=STATUS_W - 60)

    def _joint_bars(self, q: np.ndarray, x: int, y: int) -> None:
        pg = self._pg
        frac = (q - self.lower) / (self.upper - self.lower)  # (n,) position within the range
        for i, name in enumerate(self.joint_names):
            row = y + ROW_H * i
            near = min(frac[i], 1 - frac[i]) < self.warn_fraction
            self._text(name, (x, row), WARN if near else FG, width=115)
            pg.draw.rect(self.screen, DIM, (x + 120, row + 3, 200, 10), 1)
            pos = int(np.clip(frac[i], 0, 1) * 196)
            pg.draw.rect(self.screen, WARN if near else (80, 200, 120), (x + 120 + pos, row + 1, 4, 14))


class ConsoleWindow(TextPainter):
    """The pygame window (module docstring). ``keys``: key names a driver wants, passed held to ``on_keys``."""

    def __init__(self, cameras: tuple[str, ...], joint_names: tuple[str, ...], lower: np.ndarray, upper: np.ndarray,
                 keys: tuple[str, ...] = (), on_keys: Callable[[frozenset[str]], None] = lambda pressed: None,
                 attach_surface: Callable[[object], None] | None = None, warn_fraction: float = 0.1,
                 caption: str = "hmm teleop: operator console") -> None:
        if not 0 < warn_fraction < 0.5:
            raise ConfigError(f"console: need 0 < warn_fraction < 0.5, got {warn_fraction}")
        self._pg = pygame = open_pygame()
        self.camera_names, self.joint_names, self.lower, self.upper = cameras, joint_names, lower, upper
        self.warn_fraction = warn_fraction
        self.layout = ConsoleLayout.fit(len(cameras), len(joint_names), strip=attach_surface is not None)
        self.status_y = self.layout.status_y
        width, height = self.layout.width, self.layout.height
        self.screen = pygame.display.set_mode((width, height))
        pygame.display.set_caption(caption)
        self.font = pygame.font.Font(None, 22)
        self._tiles: dict[str, tuple[float, object]] = {}
        self._glyphs: dict[tuple[str, tuple[int, int, int]], object] = {}
        self.redraws = 0
        self.held: frozenset[str] = frozenset()  # console keys held now
        if attach_surface is not None:
            attach_surface(self.screen.subsurface((0, height - DRIVER_STRIP_H, width, DRIVER_STRIP_H)))
        self._keys, self._on_keys = frozenset(keys), on_keys

    def pump(self) -> bool:
        """Handle the window's events; True when the operator closed it. Only QUIT (and the key events a driver
        asked for) are taken; the rest stay queued for a driver that reads them (the keyboard)."""
        pg = self._pg
        closed = bool(pg.event.get(pg.QUIT))
        if self._keys:
            held = set(self.held)
            for event in pg.event.get((pg.KEYDOWN, pg.KEYUP, pg.WINDOWFOCUSLOST)):
                if event.type == pg.WINDOWFOCUSLOST:
                    held.clear()  # the key-up events go to another window: nothing counts as held any more
                    continue
                name = pg.key.name(event.key)
                if name in self._keys:
                    (held.add if event.type == pg.KEYDOWN else held.discard)(name)
            self.held = frozenset(held)
            self._on_keys(self.held)
        return closed

    def _camera_tiles(self, tiles: tuple[CameraTile, ...]) -> None:
        pg, shown, size = self._pg, {t.name: t for t in tiles}, self.layout.tile
        for i, name in enumerate(self.camera_names):
            rect = pg.Rect(self.layout.tiles_x + i * size[0], 0, *size)
            tile = shown.get(name)
            if tile is None or not tile.jpeg:
                pg.draw.rect(self.screen, (0, 0, 0), rect)
                self._label(f"{name}: waiting for the first frame", (rect.x + 8, rect.y + 8), DIM)
                continue
            cached = self._tiles.get(name)
            if cached is None or cached[0] != tile.time_s:  # decode only frames not drawn yet
                bgr = cv2.imdecode(np.frombuffer(tile.jpeg, np.uint8), cv2.IMREAD_COLOR)  # (H, W, 3) uint8
                surf = pg.image.frombuffer(bgr.tobytes(), (bgr.shape[1], bgr.shape[0]), "BGR")
                cached = (tile.time_s, pg.transform.smoothscale(surf, size) if surf.get_size() != size else surf)
                self._tiles[name] = cached
            self.screen.blit(cached[1], rect)
            self._label(f"{name}  {1e3 * tile.age_s:.0f} ms old", (rect.x + 8, rect.y + 6))

    def draw(self, v: ConsoleView) -> None:
        """Redraw the whole window for ``v``: status lines in the left column, joint bars in the right."""
        pg, lay = self._pg, self.layout
        self.screen.fill(BG, (0, 0, lay.width, lay.height - lay.strip_h))
        self._camera_tiles(v.cameras)
        x, y = 10, lay.status_y
        self._light(v.interface, "interface", x, y)
        self._light(v.manipulator, "manipulator", x, y + 46)
        y += 2 * 46
        self._text(f"mode {v.mode}   frame {v.frame}   speed {v.speed_scale:.2f}", (x, y))
        self._text(f"gripper {v.gripper}   dead-man {'HELD' if v.enable else 'released'}", (x, y + LINE_H))
        self._text(f"limiter: {v.limiter or 'none'}" + (f" (severity {v.severity:.2f})" if v.limiter else ""),
                   (x, y + 2 * LINE_H), WARN if v.limiter else FG)
        self._text(f"task: {v.phase or '-'}   progress {100 * v.progress:.0f}%{'   SUCCESS' if v.success else ''}"
                   f"   t = {v.time_s:.1f} s", (x, y + 3 * LINE_H))
        bar_y = y + 4 * LINE_H + 4
        pg.draw.rect(self.screen, DIM, (x, bar_y, STATUS_W - 40, 10), 1)
        pg.draw.rect(self.screen, (80, 160, 255), (x, bar_y, int((STATUS_W - 40) * np.clip(v.progress, 0, 1)), 10))
        if v.banner:
            self._text(v.banner, (x, bar_y + 16), WARN if "E-STOP" in v.banner else FG)
        self._joint_bars(v.q, lay.bars_x, lay.status_y)
        pg.display.flip()
        self.redraws += 1

    def close(self) -> None:
        if self._pg is not None:
            self._pg.display.quit()
            self._pg = None

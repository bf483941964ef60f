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
TILE = (320, 240)  # [px] camera tile size on screen
DRIVER_STRIP_H = 120  # [px] height of the strip a driver may draw into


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


class ConsoleWindow:
    """The pygame window (module docstring). ``keys``: key names a driver wants, passed held to ``on_keys``."""

    def __init__(self, cameras: tuple[str, ...], joint_names: tuple[str, ...], lower: np.ndarray, upper: np.ndarray,
                 keys: tuple[str, ...] = (), on_keys: Callable[[frozenset[str]], None] = lambda pressed: None,
                 attach_surface: Callable[[object], None] | None = None, warn_fraction: float = 0.1,
                 caption: str = "hmm teleop: operator console") -> None:
        if not 0 < warn_fraction < 0.5:
            raise ConfigError(f"console: need 0 < warn_fraction < 0.5, got {warn_fraction}")
        if os.environ.get("SDL_VIDEODRIVER") != "dummy" and not (os.environ.get("DISPLAY")
                                                                  or os.environ.get("WAYLAND_DISPLAY")):
            raise ConfigError("the operator console needs a display; run with --headless (no console) or --no-console")
        import pygame

        pygame.display.init()
        pygame.font.init()
        self._pg = pygame
        self.camera_names, self.joint_names, self.lower, self.upper = cameras, joint_names, lower, upper
        self.warn_fraction = warn_fraction
        width = max(960, TILE[0] * len(cameras))
        self.status_y = (TILE[1] if cameras else 0) + 10
        height = self.status_y + 300 + DRIVER_STRIP_H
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

    def _text(self, text: str, pos: tuple[int, int], colour: tuple[int, int, int] = FG) -> None:
        key = (text, colour)
        surf = self._glyphs.get(key)
        if surf is None:  # most labels repeat from one redraw to the next: render each once
            if len(self._glyphs) > 512:
                self._glyphs.clear()
            surf = self._glyphs[key] = self.font.render(text, True, colour)
        self.screen.blit(surf, pos)

    def _camera_tiles(self, tiles: tuple[CameraTile, ...]) -> None:
        pg, shown = self._pg, {t.name: t for t in tiles}
        for i, name in enumerate(self.camera_names):
            rect = pg.Rect(i * TILE[0], 0, *TILE)
            tile = shown.get(name)
            if tile is None or not tile.jpeg:
                pg.draw.rect(self.screen, (0, 0, 0), rect)
                self._text(f"{name}: waiting for the first frame", (rect.x + 8, rect.y + 8), DIM)
                continue
            cached = self._tiles.get(name)
            if cached is None or cached[0] != tile.time_s:  # decode only frames not drawn yet
                bgr = cv2.imdecode(np.frombuffer(tile.jpeg, np.uint8), cv2.IMREAD_COLOR)  # (H, W, 3) uint8
                surf = pg.image.frombuffer(bgr.tobytes(), (bgr.shape[1], bgr.shape[0]), "BGR")
                cached = (tile.time_s, pg.transform.smoothscale(surf, TILE) if surf.get_size() != TILE else surf)
                self._tiles[name] = cached
            self.screen.blit(cached[1], rect)
            self._text(f"{name}  {1e3 * tile.age_s:.0f} ms old", (rect.x + 6, rect.y + 4))

    def _light(self, light: LightState, label: str, x: int, y: int) -> None:
        self._pg.draw.circle(self.screen, light.rgb, (x + 16, y + 16), 14)
        self._text(f"{label}: {light.state} ({light.colour})", (x + 40, y + 2))
        if light.reason:
            self._text(light.reason[:60], (x + 40, y + 20), DIM)

    def _joint_bars(self, q: np.ndarray, x: int, y: int) -> None:
        pg = self._pg
        frac = (q - self.lower) / (self.upper - self.lower)  # (n,) position within the range
        for i, name in enumerate(self.joint_names):
            row = y + 18 * i
            near = min(frac[i], 1 - frac[i]) < self.warn_fraction
            self._text(name[:14], (x, row), WARN if near else FG)
            pg.draw.rect(self.screen, DIM, (x + 120, row + 3, 200, 10), 1)
            pos = int(np.clip(frac[i], 0, 1) * 196)
            pg.draw.rect(self.screen, WARN if near else (80, 200, 120), (x + 120 + pos, row + 1, 4, 14))

    def draw(self, v: ConsoleView) -> None:
        """Redraw the whole window for ``v``."""
        pg = self._pg
        self.screen.fill(BG, (0, 0, self.screen.get_width(), self.screen.get_height() - DRIVER_STRIP_H))
        self._camera_tiles(v.cameras)
        x, y = 10, self.status_y
        self._light(v.interface, "interface", x, y)
        self._light(v.manipulator, "manipulator", x, y + 46)
        self._text(f"mode {v.mode}   frame {v.frame}   speed {v.speed_scale:.2f}   gripper {v.gripper}"
                   f"   dead-man {'HELD' if v.enable else 'released'}", (x, y + 100))
        self._text(f"limiter: {v.limiter or 'none'}" + (f" (severity {v.severity:.2f})" if v.limiter else ""),
                   (x, y + 124), WARN if v.limiter else FG)
        self._text(f"task: {v.phase or '-'}   progress {100 * v.progress:.0f}%{'   SUCCESS' if v.success else ''}"
                   f"   t = {v.time_s:.1f} s", (x, y + 148))
        pg.draw.rect(self.screen, DIM, (x, y + 172, 300, 10), 1)
        pg.draw.rect(self.screen, (80, 160, 255), (x, y + 172, int(300 * np.clip(v.progress, 0, 1)), 10))
        if v.banner:
            self._text(v.banner[:110], (x, y + 196), WARN if "E-STOP" in v.banner else FG)
        self._joint_bars(v.q, 480, y)
        pg.display.flip()
        self.redraws += 1

    def close(self) -> None:
        if self._pg is not None:
            self._pg.display.quit()
            self._pg = None

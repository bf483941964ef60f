"""A game controller's LED (DualShock 4 light bar, DualSense, Switch Pro home ring) through SDL.

pygame has no binding for ``SDL_GameControllerSetLED``, so :class:`SdlLed` calls it through ctypes on the very
libSDL2 pygame loaded (pygame wheels bundle a renamed copy; a second copy would not know pygame's pads). Pads
without an LED, or an SDL older than 2.0.14, simply report no LED.
"""

from __future__ import annotations

import ctypes
import glob
from pathlib import Path


def pygame_sdl_path() -> str | None:
    """The libSDL2 this process loaded for pygame (pygame wheels bundle a renamed copy), or None."""
    maps = Path("/proc/self/maps")
    if maps.exists():
        for line in maps.read_text().splitlines():
            path = line.split()[-1]
            if "/libSDL2-2" in path or path.endswith(("/libSDL2.so", "/libSDL2-2.0.so.0")):
                return path
    import pygame

    root = Path(pygame.__file__).resolve().parent
    patterns = ("../pygame.libs/libSDL2-2*", ".dylibs/libSDL2*", "SDL2.dll")
    found = [p for pat in patterns for p in glob.glob(str(root / pat))]
    return found[0] if found else None


class SdlLed:
    """``SDL_GameControllerHasLED`` / ``SetLED`` on the pad with a given joystick instance id (SDL >= 2.0.14)."""

    def __init__(self) -> None:
        path = pygame_sdl_path()
        lib = None
        if path is not None:
            try:
                lib = ctypes.CDLL(path)
            except OSError:
                lib = None
        if lib is not None and hasattr(lib, "SDL_GameControllerSetLED"):
            lib.SDL_GameControllerFromInstanceID.restype = ctypes.c_void_p
            lib.SDL_GameControllerFromInstanceID.argtypes = [ctypes.c_int32]
            lib.SDL_GameControllerHasLED.argtypes = [ctypes.c_void_p]
            lib.SDL_GameControllerSetLED.argtypes = [ctypes.c_void_p, ctypes.c_uint8, ctypes.c_uint8, ctypes.c_uint8]
        else:
            lib = None
        self._lib = lib
        self._pad: int | None = None

    def attach(self, instance_id: int) -> bool:
        """Use the open controller with joystick ``instance_id``; True when it has an LED SDL can set."""
        self._pad = None
        if self._lib is not None:
            pad = self._lib.SDL_GameControllerFromInstanceID(instance_id)
            self._pad = pad if pad and self._lib.SDL_GameControllerHasLED(pad) else None
        return self._pad is not None

    def detach(self) -> None:
        self._pad = None

    def set(self, rgb: tuple[int, int, int]) -> bool:
        """Light the LED in ``rgb`` (0..255 each); False when there is none or SDL refused."""
        if self._pad is None:
            return False
        r, g, b = (max(0, min(255, int(c))) for c in rgb)
        return self._lib.SDL_GameControllerSetLED(self._pad, r, g, b) == 0

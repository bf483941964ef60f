"""Real SDL virtual game controllers for headless tests, through ctypes on the libSDL2 pygame itself loaded.

SDL (>= 2.0.14) can attach virtual joysticks that its game-controller layer treats like any plugged-in pad
(``SDL_JoystickAttachVirtualEx``; axes and buttons set with ``SDL_JoystickSetVirtualAxis`` / ``...Button``,
unplugged with ``SDL_JoystickDetachVirtual``). The library must be the very one pygame uses (pygame wheels
bundle a renamed copy in ``pygame.libs``), so it is found in this process's memory map after pygame is
imported, falling back to a search of pygame's install folders. :func:`require_sdl` skips the test when
it cannot be found. A virtual controller of type GAMECONTROLLER gets SDL's automatic mapping: axis i is
SDL_CONTROLLER_AXIS i and button i is SDL_CONTROLLER_BUTTON i, in the order below.
"""

from __future__ import annotations

import ctypes
import glob
import os
from pathlib import Path

import pytest

from drivers.gamepad.mapping import BUTTONS, STICKS, TRIGGERS

AXES = (*STICKS, *TRIGGERS)  # SDL_GameControllerAxis order
JOYSTICK_TYPE_GAMECONTROLLER = 1
DESC_VERSION = 1
RUMBLE_FN = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_uint16, ctypes.c_uint16)
LED_FN = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_uint8, ctypes.c_uint8, ctypes.c_uint8)


class _Desc(ctypes.Structure):
    """SDL_VirtualJoystickDesc of SDL 2.28 (version 1)."""

    _fields_ = [("version", ctypes.c_uint16), ("type", ctypes.c_uint16), ("naxes", ctypes.c_uint16),
                ("nbuttons", ctypes.c_uint16), ("nhats", ctypes.c_uint16), ("vendor_id", ctypes.c_uint16),
                ("product_id", ctypes.c_uint16), ("padding", ctypes.c_uint16), ("button_mask", ctypes.c_uint32),
                ("axis_mask", ctypes.c_uint32), ("name", ctypes.c_char_p), ("userdata", ctypes.c_void_p),
                ("Update", ctypes.c_void_p), ("SetPlayerIndex", ctypes.c_void_p), ("Rumble", RUMBLE_FN),
                ("RumbleTriggers", ctypes.c_void_p), ("SetLED", LED_FN), ("SendEffect", ctypes.c_void_p)]


def _find_pygame_sdl() -> str | None:
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    pygame = pytest.importorskip("pygame")
    controller = pytest.importorskip("pygame._sdl2.controller")

    controller.init()  # loads and starts SDL's joystick + game-controller subsystems
    maps = Path("/proc/self/maps")
    if maps.exists():
        for line in maps.read_text().splitlines():
            path = line.split()[-1]
            if "/libSDL2-2" in path or path.endswith(("/libSDL2.so", "/libSDL2-2.0.so.0")):
                return path
    root = Path(pygame.__file__).resolve().parent
    patterns = ("../pygame.libs/libSDL2-2*", ".dylibs/libSDL2*", "SDL2.dll")
    found = [p for pat in patterns for p in glob.glob(str(root / pat))]
    return found[0] if found else None


_SDL: ctypes.CDLL | None = None


def require_sdl() -> ctypes.CDLL:
    """pygame's libSDL2 with the virtual-joystick calls typed; skips the calling test if unavailable."""
    global _SDL
    if _SDL is None:
        path = _find_pygame_sdl()
        if path is None:
            pytest.skip("pygame's libSDL2 was not found; SDL virtual joysticks are unavailable")
        lib = ctypes.CDLL(path)
        if not hasattr(lib, "SDL_JoystickAttachVirtualEx"):
            pytest.skip(f"{path} has no SDL_JoystickAttachVirtualEx (SDL < 2.24)")
        lib.SDL_JoystickAttachVirtualEx.argtypes = [ctypes.POINTER(_Desc)]
        lib.SDL_JoystickOpen.restype = ctypes.c_void_p
        lib.SDL_JoystickClose.argtypes = [ctypes.c_void_p]
        lib.SDL_JoystickInstanceID.argtypes = [ctypes.c_void_p]
        lib.SDL_JoystickSetVirtualAxis.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int16]
        lib.SDL_JoystickSetVirtualButton.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_uint8]
        lib.SDL_GetError.restype = ctypes.c_char_p
        _SDL = lib
    return _SDL


class VirtualPad:
    """One virtual game controller: ``attach()``, set inputs by SDL name, ``detach()`` to unplug it.

    Stick values are in [-1, 1] (up and left negative, as SDL reports), triggers in [0, 1]. With
    ``rumble=True`` the pad records every rumble request SDL forwards to it in ``rumble_log`` as
    (low, high) motor strengths in [0, 1]; with ``rumble=False`` it is a pad without motors. With ``led=True``
    it has an LED (as a DualShock 4 or DualSense has; SDL then reports one) and records every colour SDL sets
    in ``led_log`` as (r, g, b).
    """

    def __init__(self, name: str = "hmm virtual pad", rumble: bool = True, led: bool = False) -> None:
        self.sdl = require_sdl()
        self.rumble_log: list[tuple[float, float]] = []
        self.led_log: list[tuple[int, int, int]] = []
        self._rumble_cb = RUMBLE_FN(self._on_rumble) if rumble else RUMBLE_FN()
        self._led_cb = LED_FN(self._on_led) if led else LED_FN()
        self._name = name.encode()
        self._js: int | None = None

    def _on_rumble(self, userdata: int, low: int, high: int) -> int:
        self.rumble_log.append((low / 0xFFFF, high / 0xFFFF))
        return 0

    def _on_led(self, userdata: int, red: int, green: int, blue: int) -> int:
        self.led_log.append((red, green, blue))
        return 0

    def attach(self) -> VirtualPad:
        """Plug the pad in (all inputs at rest)."""
        desc = _Desc(version=DESC_VERSION, type=JOYSTICK_TYPE_GAMECONTROLLER, naxes=len(AXES),
                     nbuttons=len(BUTTONS), name=self._name, Rumble=self._rumble_cb,
                     SetLED=self._led_cb)
        self._desc = desc  # SDL keeps pointers into it
        index = self.sdl.SDL_JoystickAttachVirtualEx(ctypes.byref(desc))
        if index < 0:
            raise RuntimeError(f"SDL_JoystickAttachVirtualEx failed: {self.sdl.SDL_GetError().decode()}")
        self._js = self.sdl.SDL_JoystickOpen(index)
        if not self._js:
            raise RuntimeError(f"SDL_JoystickOpen failed: {self.sdl.SDL_GetError().decode()}")
        return self

    def detach(self) -> None:
        """Unplug the pad (safe to call twice)."""
        if self._js is None:
            return
        instance = self.sdl.SDL_JoystickInstanceID(self._js)
        index = next(i for i in range(self.sdl.SDL_NumJoysticks())
                     if self.sdl.SDL_JoystickGetDeviceInstanceID(i) == instance)
        self.sdl.SDL_JoystickClose(self._js)
        self._js = None
        if self.sdl.SDL_JoystickDetachVirtual(index) != 0:
            raise RuntimeError(f"SDL_JoystickDetachVirtual failed: {self.sdl.SDL_GetError().decode()}")

    def set_axis(self, name: str, value: float) -> None:
        """Set a stick (-1..1) or trigger (0..1) by its SDL name."""
        if name in TRIGGERS:
            counts = round(-32768 + max(0.0, min(1.0, value)) * 65535)  # the trigger's full joystick range
        else:
            counts = round(max(-1.0, min(1.0, value)) * 32767) if value > -1.0 else -32768
        self.sdl.SDL_JoystickSetVirtualAxis(self._js, AXES.index(name), counts)

    def set_button(self, name: str, down: bool) -> None:
        """Press or release a button by its SDL name."""
        self.sdl.SDL_JoystickSetVirtualButton(self._js, BUTTONS.index(name), int(down))

    def release_all(self) -> None:
        """Every stick, trigger and button back at rest."""
        for name in AXES:
            self.set_axis(name, 0.0)
        for name in BUTTONS:
            self.set_button(name, False)

    def __enter__(self) -> VirtualPad:
        return self.attach()

    def __exit__(self, *exc: object) -> None:
        self.detach()

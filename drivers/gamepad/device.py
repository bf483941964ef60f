"""SDL game-controller access through pygame: hot-plug, state reads, rumble and the LED, without an event queue.

The pad's state is polled (``SDL_GameControllerUpdate``), not taken from pygame's event queue: the queue
needs a video subsystem, and the gamepad must work in headless sessions and beside a PyBullet window.
pygame is imported in :meth:`PadDevice.open`, never at module import (the CLI imports every driver).
The pad's LED goes through :class:`drivers.gamepad.led.SdlLed` (pygame has no binding for it).
"""

from __future__ import annotations

import os
from enum import StrEnum
from typing import Any

from app.core.errors import DriverError
from drivers.gamepad.led import SdlLed
from drivers.gamepad.mapping import BUTTONS, STICKS, TRIGGERS

_AXIS_CONSTANTS = {"leftx": "LEFTX", "lefty": "LEFTY", "rightx": "RIGHTX", "righty": "RIGHTY",
                   "lefttrigger": "TRIGGERLEFT", "righttrigger": "TRIGGERRIGHT"}
_BUTTON_CONSTANTS = {"dpup": "DPAD_UP", "dpdown": "DPAD_DOWN", "dpleft": "DPAD_LEFT", "dpright": "DPAD_RIGHT"}
AXIS_FULL_SCALE = 32767.0  # SDL game-controller axis counts at full deflection


class PadEvent(StrEnum):
    """What :meth:`PadDevice.update` saw happen to the pad since the last update."""

    NONE = "none"
    ATTACHED = "attached"
    DETACHED = "detached"


class PadDevice:
    """The first SDL game controller present; picks up pads plugged in later and notices unplugging."""

    def __init__(self) -> None:
        self._pg: Any = None
        self._sdl: Any = None
        self._pad: Any = None
        self.name = ""
        self.ignored: list[str] = []  # joysticks SDL has no game-controller mapping for
        self.rumble_supported = False
        self.led_supported = False
        self._led: SdlLed | None = None
        self._seen_count = -1  # joysticks present at the last scan (-1: scan on the next update)

    @property
    def present(self) -> bool:
        """True while a pad is open and attached."""
        return self._pad is not None

    def open(self) -> None:
        """Start SDL's game-controller subsystem (no pad needed: pads may be plugged in later)."""
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        # keep reading the pad while another window (PyBullet's GUI) has the keyboard focus
        os.environ.setdefault("SDL_JOYSTICK_ALLOW_BACKGROUND_EVENTS", "1")
        try:
            import pygame
            from pygame._sdl2 import controller
        except ImportError as exc:
            raise DriverError(f"the gamepad driver needs pygame 2 (pip install -r requirements.txt): {exc}") from exc
        try:
            pygame.joystick.init()
            controller.init()
        except pygame.error as exc:
            raise DriverError(f"SDL could not start its game-controller subsystem: {exc}") from exc
        self._pg, self._sdl, self._seen_count = pygame, controller, -1
        self._led = SdlLed()
        self._axes = {n: getattr(pygame, f"CONTROLLER_AXIS_{c}") for n, c in _AXIS_CONSTANTS.items()}
        self._buttons = {n: getattr(pygame, f"CONTROLLER_BUTTON_{_BUTTON_CONSTANTS.get(n, n.upper())}")
                         for n in BUTTONS}

    def close(self) -> None:
        """Close the pad (SDL's subsystems stay up: other users in the process may hold joysticks)."""
        self._release()
        self._pg = self._sdl = None

    def _release(self) -> None:
        if self._pad is not None:
            self._pad.quit()
        if self._led is not None:
            self._led.detach()
        self._pad, self.name, self.rumble_supported, self.led_supported = None, "", False, False

    def update(self) -> PadEvent:
        """Refresh SDL's state; open a newly present pad or drop an unplugged one."""
        sdl = self._sdl
        if sdl is None:
            return PadEvent.NONE
        sdl.update()
        if self._pad is not None:
            if self._pad.attached():
                return PadEvent.NONE
            self._release()
            self._seen_count = -1  # rescan: another pad may already be plugged in
            return PadEvent.DETACHED
        count = sdl.get_count()
        if count == self._seen_count:  # nothing plugged in or out since the last scan
            return PadEvent.NONE
        self._seen_count = count
        self.ignored = []
        for index in range(count):
            if not sdl.is_controller(index):
                self.ignored.append(str(self._pg.joystick.Joystick(index).get_name()))
                continue
            self._pad = sdl.Controller(index)
            self.name = str(self._pad.name)
            self.rumble_supported = True  # until a rumble request says otherwise
            instance = self._pg.joystick.Joystick(index).get_instance_id()
            self.led_supported = self._led is not None and self._led.attach(instance)
            return PadEvent.ATTACHED
        return PadEvent.NONE

    def read(self) -> dict[str, float]:
        """Every axis and button as read: sticks in [-1, 1] (up and left negative), triggers in [0, 1],
        buttons 0 or 1. Empty when no pad is present."""
        pad = self._pad
        if pad is None:
            return {}
        state = {n: max(-1.0, min(1.0, pad.get_axis(self._axes[n]) / AXIS_FULL_SCALE)) for n in (*STICKS, *TRIGGERS)}
        state.update({n: float(pad.get_button(self._buttons[n])) for n in BUTTONS})
        return state

    def rumble(self, low: float, high: float, duration_ms: int) -> bool:
        """Run the low- and high-frequency motors at strengths in [0, 1]; False if the pad cannot rumble."""
        if self._pad is None or not self.rumble_supported:
            return False
        if low <= 0.0 and high <= 0.0:
            self._pad.stop_rumble()
            return True
        self.rumble_supported = bool(self._pad.rumble(low, high, duration_ms))
        return self.rumble_supported

    def set_led(self, rgb: tuple[int, int, int]) -> bool:
        """Light the pad's LED in ``rgb`` (0..255 each); False if the pad has none (most pads) or SDL refused."""
        if self._pad is None or not self.led_supported or self._led is None:
            return False
        return self._led.set(rgb)

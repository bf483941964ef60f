"""A second dead-man device (``--pedal``): a USB foot pedal seen as a keyboard key or a joystick button.

Two sources, both read without taking events from anyone else's queue:

- ``key:NAME``: the pedal types a key (pygame's name: ``f12``, ``left ctrl``, ``b``) into the operator console.
  The console tracks the key from its key events (nothing stays held when the window loses focus) and hands it
  over every tick through the console keys (:attr:`~drivers.base.Driver.console_keys`). It needs the console
  window, and a driver that reads the pygame event queue itself (the keyboard driver) sees the keys first: use
  a joystick pedal with it.
- ``joy:INDEX:BUTTON``: button BUTTON of SDL joystick INDEX (any joystick, not only game controllers), read by
  polling SDL (``SDL_JoystickUpdate``) with background events allowed, as the gamepad driver does. Unplugging
  is noticed at once; a pedal plugged back in at the same index is opened again.

:func:`make_source` parses the flag. The session combines the pedal with the driver in
:mod:`app.session.pedal` (fresh press, watchdog). pygame is imported when a source opens, never at import.
"""

from __future__ import annotations

import os
import warnings
from abc import ABC, abstractmethod
from typing import Any

from app.core.errors import ConfigError, DriverError


class PedalSource(ABC):
    """One pedal input. Attributes: description (for messages and health); console_keys (the console keys it
    needs)."""

    description: str = ""
    console_keys: tuple[str, ...] = ()

    @abstractmethod
    def open(self) -> None:
        """Start reading; DriverError says what to check."""

    @abstractmethod
    def read(self, now_s: float) -> tuple[bool, float] | None:
        """(pressed, loop time [s] it was read at), or None when it cannot be read now (never blocks)."""

    def on_keys(self, pressed: frozenset[str], now_s: float) -> None:  # noqa: B027 - only the key source
        """The console keys held now, delivered at loop time ``now_s`` [s]."""

    def close(self) -> None:  # noqa: B027 - nothing to release by default
        """Stop reading (safe to call twice)."""


class KeyPedal(PedalSource):
    """A pedal typing pygame key ``name`` into the operator console (module docstring)."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.description = f"pedal key {name!r}"
        self.console_keys = (name,)
        self._state: tuple[bool, float] | None = None

    def open(self) -> None:
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        import pygame

        try:
            with warnings.catch_warnings():  # the name table needs no initialised pygame (the console starts it)
                warnings.simplefilter("ignore")
                pygame.key.key_code(self.name)
        except ValueError:
            raise DriverError(f"--pedal key:{self.name}: pygame knows no key {self.name!r}; use its key name "
                              "(e.g. key:f12, key:b, key:left ctrl)") from None
        self._state = None

    def read(self, now_s: float) -> tuple[bool, float] | None:
        return self._state

    def on_keys(self, pressed: frozenset[str], now_s: float) -> None:
        self._state = (self.name in pressed, now_s)


class JoystickPedal(PedalSource):
    """Button ``button`` of SDL joystick ``index`` (module docstring)."""

    def __init__(self, index: int, button: int) -> None:
        self.index, self.button = index, button
        self.description = f"pedal joystick {index} button {button}"
        self._pg: Any = None
        self._sdl: Any = None
        self._stick: Any = None
        self._instance = -1
        self._count = -1

    def open(self) -> None:
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        os.environ.setdefault("SDL_JOYSTICK_ALLOW_BACKGROUND_EVENTS", "1")
        try:
            import pygame
            from pygame._sdl2 import controller
        except ImportError as exc:
            raise DriverError(f"a joystick pedal needs pygame 2 (pip install -r requirements.txt): {exc}") from exc
        try:
            pygame.joystick.init()
            controller.init()  # its update() polls every joystick (SDL_JoystickUpdate), no event queue needed
        except pygame.error as exc:
            raise DriverError(f"SDL could not start its joystick subsystem: {exc}") from exc
        self._pg, self._sdl = pygame, controller
        controller.update()
        if not self._attach():
            raise DriverError(f"--pedal joy:{self.index}:{self.button}: SDL sees {pygame.joystick.get_count()} "
                              f"joystick(s); plug the pedal in (index {self.index}, button {self.button}) or pick "
                              "another index")

    def _attach(self) -> bool:
        """Open the joystick at ``index`` if it is present and has the button."""
        pg = self._pg
        self._count = pg.joystick.get_count()
        if self.index >= self._count:
            return False
        stick = pg.joystick.Joystick(self.index)
        if self.button >= stick.get_numbuttons():
            raise DriverError(f"--pedal joy:{self.index}:{self.button}: {stick.get_name()!r} has "
                              f"{stick.get_numbuttons()} buttons (0..{stick.get_numbuttons() - 1})")
        self._stick, self._instance = stick, stick.get_instance_id()
        return True

    def _present(self) -> bool:
        """Whether the opened joystick is still plugged in (SDL is rescanned when the joystick count changes)."""
        pg = self._pg
        count = pg.joystick.get_count()
        if count != self._count:
            self._count = count
            ids = {pg.joystick.Joystick(i).get_instance_id() for i in range(count)}
            if self._instance not in ids:
                self._stick = None
                try:
                    self._attach()  # plugged back in (or another pedal at the index)
                except DriverError:
                    self._stick = None
        return self._stick is not None

    def read(self, now_s: float) -> tuple[bool, float] | None:
        if self._sdl is None:
            return None
        self._sdl.update()
        if not self._present():
            return None
        return bool(self._stick.get_button(self.button)), now_s

    def close(self) -> None:
        self._stick, self._pg, self._sdl = None, None, None


def make_source(spec: str) -> PedalSource:
    """The pedal ``--pedal`` names: ``key:NAME`` or ``joy:INDEX:BUTTON`` (ConfigError says the valid forms)."""
    kind, _, rest = spec.partition(":")
    if kind == "key" and rest:
        return KeyPedal(rest)
    if kind == "joy":
        index, _, button = rest.partition(":")
        if index.isdigit() and button.isdigit():
            return JoystickPedal(int(index), int(button))
    raise ConfigError(f"--pedal {spec!r}: use key:NAME (a pygame key name, e.g. key:f12) or joy:INDEX:BUTTON "
                      "(e.g. joy:0:0)")

"""Operator-console keys for the phone: the buttons of apps that send none, and the operator's re-pair.

SensaGram and Sensorstream stream sensors only. While one of them is paired, the keys held in the operator
console's window are the phone's buttons (pygame key names):

=========  ===================================================================
SPACE      dead-man (Actuation): hold to move
UP or W    forward arrow: move along the line the phone's top edge points at
DOWN or S  backward arrow
O          Orientation: hold to turn the tool the way the phone turns
RETURN     tool: held opens it, released closes it (while the dead-man is held)
P          re-pair: forget the paired phone; the next sender of a valid packet pairs
=========  ===================================================================

A held SPACE moves the arm only if it was pressed while the phone's readings were fresh: after connecting,
a watchdog trip, a re-pair or the console's keys going stale, release it and press it again. Keys older than
the watchdog count as released. The project's own packets carry their buttons; then only P is used.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

from drivers.phone.packets import PhoneButtons

KEY_BUTTONS: dict[str, str] = {"space": "actuate", "up": "forward", "w": "forward", "down": "backward",
                               "s": "backward", "o": "orientation", "return": "tool"}
REPAIR_KEY = "p"
CONSOLE_KEYS: tuple[str, ...] = (*KEY_BUTTONS, REPAIR_KEY)
HELP = "phone keys: SPACE dead-man  UP/W forward  DOWN/S backward  O orientation  RETURN tool open  P re-pair"
BG, FG = (25, 25, 30), (230, 230, 230)


def buttons_from_keys(pressed: Iterable[str]) -> PhoneButtons:
    """The phone buttons that the held console keys stand for."""
    held = {KEY_BUTTONS[k] for k in pressed if k in KEY_BUTTONS}
    return PhoneButtons(**{name: True for name in held})


def held_text(buttons: PhoneButtons) -> str:
    """Held buttons as a short label, e.g. ``dead-man + forward`` (``none``)."""
    order = ("actuate", "forward", "backward", "orientation", "tool")
    held = [{"actuate": "dead-man"}.get(n, n) for n in order if getattr(buttons, n)]
    return " + ".join(held) or "none"


class ConsoleStrip:
    """Draws the phone's key help and state into the console's driver strip (a pygame surface)."""

    def __init__(self, surface: object) -> None:
        import pygame

        pygame.font.init()
        self.surface = surface
        self.font = pygame.font.Font(None, 22)
        self.redraws = 0
        self._shown: tuple[str, ...] = ()

    def show(self, lines: tuple[str, ...]) -> None:
        """Redraw when the text changed (the console flips the window)."""
        if lines == self._shown:
            return
        self._shown = lines
        self.surface.fill(BG)
        for row, text in enumerate(lines):
            self.surface.blit(self.font.render(text, True, FG), (10, 8 + 26 * row))
        self.redraws += 1


class DeadMan:
    """"Release then press again" for one source of the dead-man: held counts only once armed, and a
    release while the readings are fresh arms it."""

    def __init__(self, armed: bool) -> None:
        self.armed = armed

    def enables(self, held: bool) -> bool:
        """Whether ``held`` enables motion now (call only while the phone's readings are fresh)."""
        self.armed = self.armed or not held
        return held and self.armed


class ConsoleKeys:
    """The console keys last reported and when [s, monotonic]."""

    def __init__(self) -> None:
        self.held: frozenset[str] = frozenset()
        self.at_s = -math.inf
        self.buttons = PhoneButtons()

    def update(self, pressed: Iterable[str], t_s: float) -> bool:
        """Record the held keys; returns True when the re-pair key went down."""
        held = frozenset(pressed) & frozenset(CONSOLE_KEYS)
        repair = REPAIR_KEY in held and REPAIR_KEY not in self.held
        self.held, self.at_s, self.buttons = held, t_s, buttons_from_keys(held)
        return repair

    def fresh(self, t_s: float, max_age_s: float) -> bool:
        """Whether the keys were reported within ``max_age_s`` [s]."""
        return t_s - self.at_s <= max_age_s

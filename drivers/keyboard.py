"""Keyboard driver: a pygame window whose keys drive the six task axes, dead-man, gripper, frame, speed.

Keys (shown in the window): W/S forward/back (+y/-y), D/A right/left (+x/-x), R/F up/down (+z/-z),
I/K roll about x, L/J yaw about z, O/U pitch about y; hold SPACE as the dead-man; G toggles the
gripper (open/close); T switches base/tool frame; +/- change the speed scale in steps of 0.1.
Key state is tracked from the event queue (so posted events drive it in headless tests).
"""

from __future__ import annotations

import os

from app.core.command import Frame, Gripper, OperatorCommand
from app.core.errors import DriverError
from app.core.observation import Observation
from drivers.base import Driver, DriverContext, DriverPlugin, Health, HealthState

# pygame key name -> (twist axis, sign)
AXIS_KEYS: dict[str, tuple[int, float]] = {
    "d": (0, 1.0), "a": (0, -1.0), "w": (1, 1.0), "s": (1, -1.0), "r": (2, 1.0), "f": (2, -1.0),
    "i": (3, 1.0), "k": (3, -1.0), "o": (4, 1.0), "u": (4, -1.0), "l": (5, 1.0), "j": (5, -1.0),
}
HELP = ("W/S fwd/back  A/D left/right  R/F up/down  I/K roll  U/O pitch  J/L yaw",
        "hold SPACE: dead-man   G: gripper   T: base/tool frame   +/-: speed")


class KeyboardDriver(Driver):
    """Task-space jogging from the keyboard at a live speed scale."""

    name = "keyboard"
    live = True  # a person in real time: the loop is paced to the wall clock
    stale_after_s = 1e9  # the keyboard state is read every poll; it never goes stale

    def __init__(self, window_size: tuple[int, int] = (640, 120)) -> None:
        self.window_size = window_size
        self._pg = None
        self._pressed: set[str] = set()
        self.frame = Frame.BASE
        self.gripper = Gripper.HOLD
        self.speed_scale = 0.5

    def connect(self) -> None:
        if os.environ.get("SDL_VIDEODRIVER") != "dummy" and not os.environ.get("DISPLAY"):
            raise DriverError("the keyboard driver needs a window: no DISPLAY; use --headless with another driver")
        import pygame

        pygame.display.init()
        pygame.font.init()
        self._screen = pygame.display.set_mode(self.window_size)
        pygame.display.set_caption("hmm teleop: keyboard")
        self._font = pygame.font.Font(None, 22)
        self._pg = pygame

    def disconnect(self) -> None:
        if self._pg is not None:
            self._pg.display.quit()
            self._pg = None

    @property
    def health(self) -> Health:
        if self._pg is None:
            return Health(HealthState.DISCONNECTED, "window closed")
        return Health(HealthState.OK, f"frame {self.frame.value}, speed {self.speed_scale:.1f}")

    def attach_surface(self, surface: object) -> None:
        """Draw the key help and status into ``surface`` (a strip of the operator console), not a window."""
        self._screen = surface

    def _handle(self, event: object) -> None:
        pg = self._pg
        if event.type == pg.QUIT:
            raise KeyboardInterrupt("window closed")
        if event.type not in (pg.KEYDOWN, pg.KEYUP):
            return
        key = pg.key.name(event.key)
        if event.type == pg.KEYUP:
            self._pressed.discard(key)
            return
        self._pressed.add(key)
        if key == "g":
            self.gripper = Gripper.CLOSE if self.gripper is not Gripper.CLOSE else Gripper.OPEN
        elif key == "t":
            self.frame = Frame.TOOL if self.frame is Frame.BASE else Frame.BASE
        elif key in ("=", "+", "[+]"):
            self.speed_scale = min(1.0, round(self.speed_scale + 0.1, 2))
        elif key in ("-", "[-]"):
            self.speed_scale = max(0.1, round(self.speed_scale - 0.1, 2))

    def poll(self, now_s: float, obs: Observation | None) -> OperatorCommand | None:
        if self._pg is None:
            return None
        for event in self._pg.event.get():
            self._handle(event)
        twist = [0.0] * 6
        for key in self._pressed:
            if key in AXIS_KEYS:
                axis, sign = AXIS_KEYS[key]
                twist[axis] = max(-1.0, min(1.0, twist[axis] + sign))
        self._draw(obs)
        return OperatorCommand(timestamp_s=now_s, enable="space" in self._pressed, twist=tuple(twist),
                               frame=self.frame, gripper=self.gripper, speed_scale=self.speed_scale,
                               source=self.name)

    def _draw(self, obs: Observation | None) -> None:
        screen, font = self._screen, self._font
        screen.fill((25, 25, 30))
        status = (f"dead-man {'ON' if 'space' in self._pressed else 'off'}   frame {self.frame.value}   "
                  f"speed {self.speed_scale:.1f}   gripper {self.gripper.value}")
        if obs is not None and obs.limiter:
            status += f"   limiter: {obs.limiter}"
        for row, text in enumerate((*HELP, status)):
            screen.blit(font.render(text, True, (230, 230, 230)), (10, 10 + 30 * row))
        self._pg.display.flip()


def _create(ctx: DriverContext) -> KeyboardDriver:
    return KeyboardDriver()


PLUGIN = DriverPlugin(name="keyboard", summary="keyboard jogging in a pygame window", create=_create)

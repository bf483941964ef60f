"""Scripted and keyboard-driven phone motions for the emulator: a pose (azimuth, pitch, roll, buttons) per time."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

from drivers.phone.packets import PhoneButtons


@dataclass(frozen=True)
class PhonePose:
    """A phone state: azimuth, pitch, roll [rad] (Android getOrientation convention) and buttons."""

    azimuth: float = 0.0
    pitch: float = 0.0
    roll: float = 0.0
    buttons: PhoneButtons = field(default_factory=PhoneButtons)


def point(t_s: float) -> PhonePose:
    """Flat for 0.5 s, then the dead-man and forward arrow held while the phone sweeps +/-45 deg of heading
    and tips its top edge up to 30 deg (a tool moving along the line the phone points at)."""
    if t_s < 0.5:
        return PhonePose()
    tau = t_s - 0.5
    return PhonePose(azimuth=math.radians(45) * math.sin(2 * math.pi * tau / 6.0),
                     pitch=-math.radians(30) * (1 - math.cos(2 * math.pi * tau / 8.0)) / 2,
                     buttons=PhoneButtons(forward=True, actuate=True))


def orient(t_s: float) -> PhonePose:
    """Flat for 0.5 s, then the Orientation button and dead-man held while the phone rolls +/-20 deg."""
    if t_s < 0.5:
        return PhonePose()
    return PhonePose(roll=math.radians(20) * math.sin(2 * math.pi * (t_s - 0.5) / 4.0),
                     buttons=PhoneButtons(orientation=True, actuate=True))


def still(t_s: float) -> PhonePose:
    """Flat on the table, no buttons."""
    return PhonePose()


SCRIPTS: dict[str, Callable[[float], PhonePose]] = {"point": point, "orient": orient, "still": still}
KEYS_HELP = ("keys: j/l heading -/+ 5 deg, i/k top edge up/down 5 deg, u/o roll -/+ 5 deg, w forward on/off, "
             "s backward on/off, p Orientation on/off, space dead-man on/off, t tool on/off, x quit")
_KEY_ANGLES = {"j": ("azimuth", -5), "l": ("azimuth", 5), "i": ("pitch", -5), "k": ("pitch", 5),
               "u": ("roll", -5), "o": ("roll", 5)}
_KEY_BUTTONS = {"w": "forward", "s": "backward", "p": "orientation", " ": "actuate", "t": "tool"}


class KeyboardPhone:
    """Keyboard-driven phone (see :data:`KEYS_HELP`); buttons toggle because terminals report no key release."""

    def __init__(self) -> None:
        self.pose = PhonePose()
        self.quit = False

    def key(self, char: str) -> None:
        """Apply one key press (unknown keys are ignored)."""
        if char in _KEY_ANGLES:
            name, step_deg = _KEY_ANGLES[char]
            self.pose = replace(self.pose, **{name: getattr(self.pose, name) + math.radians(step_deg)})
        elif char in _KEY_BUTTONS:
            name = _KEY_BUTTONS[char]
            self.pose = replace(self.pose, buttons=replace(self.pose.buttons,
                                                           **{name: not getattr(self.pose.buttons, name)}))
        elif char == "x":
            self.quit = True

    def __call__(self, t_s: float) -> PhonePose:
        return self.pose

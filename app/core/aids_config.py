"""The operator aids' session settings (docs/operator-aids.md): which aids run, the output smoothing's limits,
the second-device dead-man (foot pedal) and the console's stereo view. Validated at construction."""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass

from app.core.errors import ConfigError

TWIST_AIDS = ("fixture", "proximity", "keepout")  # the command path's twist aids, in the order they run
AID_NAMES = (*TWIST_AIDS, "predict", "smooth")  # everything --aids can switch on
PEDAL_MODES = ("and", "replace")
STEREO_VIEWS = ("side-by-side", "anaglyph")


def parse_aids(text: str) -> tuple[str, ...]:
    """``--aids``: names joined by '+' (``fixture+keepout``), or ``none``; ConfigError lists the valid names."""
    if text in ("", "none"):
        return ()
    names = tuple(n for n in text.split("+") if n)
    bad = [n for n in names if n not in AID_NAMES]
    if bad or not names or len(set(names)) != len(names):
        raise ConfigError(f"--aids {text!r}: join aids with '+' from: {', '.join(AID_NAMES)} (each at most once), "
                          "or none")
    return names


@dataclass(frozen=True)
class AidsConfig:
    """Operator-aid settings.

    Attributes:
        aids: aids switched on at the start (``--aids``, from :data:`AID_NAMES`); the twist aids can be toggled
            live from the console.
        smooth_accel_radps2, smooth_jerk_radps3: the jerk-limited output smoothing's per-joint acceleration
            [rad/s^2] and jerk [rad/s^3] limits (``--aids smooth``).
        pedal: the second-device dead-man, ``key:NAME`` (a pygame key name) or ``joy:INDEX:BUTTON``; "" none.
        pedal_mode: ``and`` (the pedal and the driver's own dead-man) or ``replace`` (the pedal instead of it).
        pedal_watchdog_s: no motion once the pedal could not be read for this long [s].
        stereo_view: how the console shows a stereo camera pair (``side-by-side`` or ``anaglyph``).
    """

    aids: tuple[str, ...] = ()
    smooth_accel_radps2: float = 1.0
    smooth_jerk_radps3: float = 8.0
    pedal: str = ""
    pedal_mode: str = "and"
    pedal_watchdog_s: float = 0.2
    stereo_view: str = "side-by-side"

    def __post_init__(self) -> None:
        parse_aids("+".join(self.aids))
        for flag, value in (("--smooth-accel", self.smooth_accel_radps2), ("--smooth-jerk", self.smooth_jerk_radps3),
                            ("--pedal-watchdog", self.pedal_watchdog_s)):
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"{flag} must be a finite number > 0, got {value!r}")
        if self.pedal_mode not in PEDAL_MODES:
            raise ConfigError(f"--pedal-mode must be one of: {', '.join(PEDAL_MODES)}, got {self.pedal_mode!r}")
        if self.stereo_view not in STEREO_VIEWS:
            raise ConfigError(f"--stereo-view must be one of: {', '.join(STEREO_VIEWS)}, got {self.stereo_view!r}")

    def on(self, name: str) -> bool:
        """True when aid ``name`` is switched on at the start."""
        return name in self.aids

    @classmethod
    def from_args(cls, args: argparse.Namespace | None) -> AidsConfig:
        """The settings from the parsed CLI flags (missing flags take the defaults)."""
        d = cls()
        return cls(parse_aids(getattr(args, "aids", "none") or "none"),
                   getattr(args, "smooth_accel", d.smooth_accel_radps2),
                   getattr(args, "smooth_jerk", d.smooth_jerk_radps3), getattr(args, "pedal", d.pedal) or "",
                   getattr(args, "pedal_mode", d.pedal_mode), getattr(args, "pedal_watchdog", d.pedal_watchdog_s),
                   getattr(args, "stereo_view", d.stereo_view))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The aid flags (grouped under "operator aids")."""
    d = AidsConfig()
    g = parser.add_argument_group("operator aids (docs/operator-aids.md)")
    g.add_argument("--aids", default="none", metavar="LIST",
                   help=f"aids switched on, joined by '+' from: {', '.join(AID_NAMES)} (default none); the console's "
                        "V key toggles the fixture")
    g.add_argument("--smooth-accel", type=float, default=d.smooth_accel_radps2, metavar="RAD_S2",
                   help=f"--aids smooth: joint acceleration limit [rad/s^2] (default {d.smooth_accel_radps2:g})")
    g.add_argument("--smooth-jerk", type=float, default=d.smooth_jerk_radps3, metavar="RAD_S3",
                   help=f"--aids smooth: joint jerk limit [rad/s^3] (default {d.smooth_jerk_radps3:g})")
    g.add_argument("--pedal", default="", metavar="SOURCE",
                   help="a second dead-man: key:NAME (a key of the console window, e.g. key:f12) or "
                        "joy:INDEX:BUTTON (a joystick button, e.g. joy:0:0)")
    g.add_argument("--pedal-mode", default=d.pedal_mode, choices=PEDAL_MODES,
                   help="and: the pedal and the driver's dead-man; replace: the pedal instead (default and)")
    g.add_argument("--pedal-watchdog", type=float, default=d.pedal_watchdog_s, metavar="S",
                   help=f"no motion after the pedal was unreadable this long [s] (default {d.pedal_watchdog_s:g})")
    g.add_argument("--stereo-view", default=d.stereo_view, choices=STEREO_VIEWS,
                   help="console view of the stereo-tracking pair (default side-by-side)")

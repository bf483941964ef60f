"""The operator aids' session settings (``SessionConfig.aids``; docs/operator-aids.md): which aids run, the output
smoothing's limits, the second-device dead-man (foot pedal) and the console's stereo view. Each field declares its
flag (:func:`~app.core.settings.setting`)."""

from __future__ import annotations

from dataclasses import dataclass

from app.core.errors import ConfigError
from app.core.settings import Settings, setting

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
class AidsConfig(Settings):
    """Operator-aid settings.

    Attributes:
        aids: aids switched on at the start, '+'-joined from :data:`AID_NAMES` or ``none`` (``names`` lists them);
            the fixture can be toggled from the console.
        smooth_accel_radps2, smooth_jerk_radps3: the output smoothing's per-joint limits [rad/s^2], [rad/s^3].
        pedal: the second-device dead-man, ``key:NAME`` or ``joy:INDEX:BUTTON``; "" none.
        pedal_mode: ``and`` (the pedal and the driver's own dead-man) or ``replace`` (the pedal instead of it).
        pedal_watchdog_s: no motion once the pedal could not be read for this long [s].
        stereo_view: how the console shows a stereo camera pair.
    """

    TITLE = "operator aids (docs/operator-aids.md)"
    aids: str = setting("none", "--aids", f"aids switched on, joined by '+' from: {', '.join(AID_NAMES)}; the "
                        "console's V key toggles the fixture", metavar="LIST")
    smooth_accel_radps2: float = setting(1.0, "--smooth-accel", "--aids smooth: joint acceleration limit",
                                         unit="rad/s^2", gt=0, le=1000)
    smooth_jerk_radps3: float = setting(8.0, "--smooth-jerk", "--aids smooth: joint jerk limit", unit="rad/s^3",
                                        gt=0, le=100_000)
    pedal: str = setting("", "--pedal", "a second dead-man: key:NAME (a key of the console window, e.g. key:f12) or "
                         "joy:INDEX:BUTTON (a joystick button, e.g. joy:0:0)", metavar="SOURCE")
    pedal_mode: str = setting("and", "--pedal-mode", "and: the pedal and the driver's dead-man; replace: the pedal "
                              "instead", choices=PEDAL_MODES)
    pedal_watchdog_s: float = setting(0.2, "--pedal-watchdog", "no motion after the pedal was unreadable this long",
                                      unit="s", gt=0, le=10)
    stereo_view: str = setting("side-by-side", "--stereo-view", "console view of a stereo camera pair (--cameras "
                               "stereo-tracking or stereo)", choices=STEREO_VIEWS)

    def __post_init__(self) -> None:
        super().__post_init__()
        parse_aids(self.aids)

    @property
    def names(self) -> tuple[str, ...]:
        """The aids switched on at the start, in the order given."""
        return parse_aids(self.aids)

    def on(self, name: str) -> bool:
        """True when aid ``name`` is switched on at the start."""
        return name in self.names

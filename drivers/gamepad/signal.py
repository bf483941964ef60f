"""The seed's joystick signal chain (section 4.6.3.3): zero calibration, then deadband / fine / coarse bands.

1. **Zero calibration.** With the sticks in neutral, every analog input is read and that reading becomes its
   zero; later readings have it subtracted and are rescaled so full deflection is still +-1. A reading more
   than ``rest_limit`` from centre is refused (the stick is being held, so it is not a zero).
2. **Bands.** ``|v| < deadband`` is zero; from the deadband to ``coarse`` the output rises with the fine
   gain; from ``coarse`` to full deflection it rises with the coarse gain, ``coarse_gain_ratio`` times the
   fine gain (the seed used five). The curve is continuous and reaches 1 at full deflection, so the fine
   band gives slow, precise creep and the coarse band the fast moves.

All values are normalised and dimensionless: sticks in [-1, 1], triggers in [0, 1].
"""

from __future__ import annotations

from dataclasses import dataclass

from app.core.errors import ConfigError


@dataclass(frozen=True)
class Bands:
    """Band thresholds (fractions of full deflection) and the coarse / fine gain ratio.

    Attributes:
        deadband: deflections below this give zero.
        coarse: deflections from here on use the coarse gain.
        coarse_gain_ratio: coarse gain divided by fine gain (the seed's factor: 5).
        rest_limit: zero calibration refuses an input deflected more than this.
        trigger_press: a trigger used as a button counts as held above this.
    """

    deadband: float = 0.10
    coarse: float = 0.60
    coarse_gain_ratio: float = 5.0
    rest_limit: float = 0.25
    trigger_press: float = 0.5

    def __post_init__(self) -> None:
        if not 0.0 <= self.deadband < self.coarse < 1.0:
            raise ConfigError(f"bands need 0 <= deadband < coarse < 1, got deadband {self.deadband}, "
                              f"coarse {self.coarse}")
        if not self.coarse_gain_ratio >= 1.0:
            raise ConfigError(f"coarse_gain_ratio must be >= 1 (coarse at least as fast as fine), "
                              f"got {self.coarse_gain_ratio}")
        if not 0.0 < self.rest_limit < 1.0:
            raise ConfigError(f"rest_limit must lie in (0, 1), got {self.rest_limit}")
        if not 0.0 < self.trigger_press < 1.0:
            raise ConfigError(f"trigger_press must lie in (0, 1), got {self.trigger_press}")

    @property
    def fine_gain(self) -> float:
        """Slope of the fine band (output per unit deflection), chosen so full deflection gives 1."""
        return 1.0 / ((self.coarse - self.deadband) + self.coarse_gain_ratio * (1.0 - self.coarse))

    @property
    def coarse_gain(self) -> float:
        """Slope of the coarse band: ``coarse_gain_ratio`` times the fine gain."""
        return self.coarse_gain_ratio * self.fine_gain

    def apply(self, value: float) -> float:
        """Banded output in [-1, 1] of a calibrated deflection ``value`` in [-1, 1] (sign kept)."""
        mag = min(abs(value), 1.0)
        if mag < self.deadband:
            return 0.0
        if mag < self.coarse:
            out = self.fine_gain * (mag - self.deadband)
        else:
            out = self.fine_gain * (self.coarse - self.deadband) + self.coarse_gain * (mag - self.coarse)
        return min(out, 1.0) if value >= 0 else -min(out, 1.0)


class ZeroCalibration:
    """Per-input zero offsets, read with the sticks at rest and subtracted from later readings."""

    def __init__(self, rest_limit: float) -> None:
        self.rest_limit = rest_limit
        self.offsets: dict[str, float] = {}

    @property
    def calibrated(self) -> bool:
        """True once a calibration has been accepted."""
        return bool(self.offsets)

    def calibrate(self, readings: dict[str, float]) -> str:
        """Take ``readings`` (input name -> raw value) as the zeros; returns "" or why they were refused.

        A refused calibration keeps the previous zeros (or none, so no motion is allowed).
        """
        held = {name: v for name, v in readings.items() if abs(v) > self.rest_limit}
        if held:
            worst = max(held, key=lambda n: abs(held[n]))
            return (f"calibration refused: {worst} reads {held[worst]:+.2f} (rest limit {self.rest_limit:.2f}); "
                    "let the sticks and triggers rest and press recalibrate")
        self.offsets = dict(readings)
        return ""

    def apply(self, name: str, raw: float, bipolar: bool) -> float:
        """Calibrated deflection: ``raw`` minus its zero, rescaled so the remaining travel spans to +-1.

        ``bipolar`` inputs (sticks) give [-1, 1]; unipolar ones (triggers) give [0, 1].
        """
        zero = self.offsets.get(name, 0.0)
        delta = raw - zero
        span = (1.0 - zero) if delta >= 0 else (1.0 + zero)
        value = delta / span if span > 0 else 0.0
        return max(-1.0 if bipolar else 0.0, min(1.0, value))

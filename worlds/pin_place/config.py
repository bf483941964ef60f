"""Settings of the pin placement world (``--pin-*``)."""

from __future__ import annotations

from dataclasses import dataclass

from app.core.errors import ConfigError
from app.core.settings import Settings, setting

PLATE_APOTHEM_M = 0.20  # [m] the clevis plates' inner radius (their 12-gon's apothem)


@dataclass(frozen=True)
class PinConfig(Settings):
    """Pin and clevis settings [m] and the success tolerances.

    Defaults: the seed's 6-inch (152 mm) drag pin, 0.60 m long, solid steel (85 kg); 6 mm diametral hole
    clearance; 50 mm plates 150 mm apart; 3 degrees and 5 mm alignment; 0.5 s settle after release.
    The gripper opens 0.04..0.24 m, hence the pin diameter's range.
    """

    TITLE = "pin_place world"
    pin_diameter_m: float = setting(0.152, "--pin-diameter", "pin diameter (6 inch)", unit="m", ge=0.05, le=0.21)
    pin_length_m: float = setting(0.60, "--pin-length", "pin length", unit="m", gt=0, le=1.2)
    hole_clearance_m: float = setting(0.006, "--pin-hole-clearance", "diametral hole clearance", unit="m", gt=0,
                                      le=0.1, aliases=("--hole-clearance",))
    plate_thickness_m: float = setting(0.05, "--pin-plate-thickness", "clevis plate thickness", unit="m", gt=0,
                                       le=0.2, aliases=("--plate-thickness",))
    plate_gap_m: float = setting(0.15, "--pin-plate-gap", "gap between the clevis plates", unit="m", gt=0, le=0.5,
                                 aliases=("--plate-gap",))
    angle_tol_deg: float = setting(3.0, help="axis angle tolerance of a placed pin", unit="deg", gt=0, le=90)
    offset_tol_m: float = setting(0.005, help="axis offset tolerance of a placed pin", unit="m", gt=0, le=0.1)
    settle_s: float = setting(0.5, help="time untouched after release for success", unit="s", ge=0, le=60)

    def __post_init__(self) -> None:
        super().__post_init__()
        through = 2 * self.plate_thickness_m + self.plate_gap_m
        if self.pin_length_m < through + 0.30:
            raise ConfigError(f"--pin-length {self.pin_length_m:g} m must exceed the clevis ({through:.3f} m) by "
                              "0.30 m so the gripper can hold it outside the front plate")
        if self.pin_diameter_m / 2 + self.hole_clearance_m / 2 >= PLATE_APOTHEM_M - 0.03:
            raise ConfigError("the hole does not fit the 0.20 m clevis plates; choose a smaller --pin-diameter or "
                              "--pin-hole-clearance")

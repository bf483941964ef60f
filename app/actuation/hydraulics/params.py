"""Hydraulic parameters: the TOML config (app/actuation/hydraulics/defaults.toml) as validated dataclasses.

A user file given with ``config_path`` is merged over the defaults table by table, so it only needs the
values it changes (e.g. one ``[joints.elbow]`` table). Every number is SI: [Pa], [m], [m^2], [m^3], [s].
"""

from __future__ import annotations

import difflib
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from app.core.errors import ConfigError

DEFAULTS_PATH = Path(__file__).with_name("defaults.toml")
DRIVES = ("motor", "cylinder", "linear_cylinder")
DRIVE_KEYS = ("drive", "displacement_m3_per_rad", "gear_ratio", "area_m2", "stroke_m", "a_m", "b_m", "d_m",
              "angle_at_zero_rad", "direction", "line_volume_m3", "area_gradient_m", "spool_stroke_m",
              "discharge_coefficient", "leakage_m3_per_s_pa", "damping", "spool_time_constant_s", "ramp_time_s")


@dataclass(frozen=True)
class Linkage:
    """Cylinder-to-revolute-joint triangle: (x + d)^2 = a^2 + b^2 - 2 a b cos(theta_c).

    Attributes:
        a_m, b_m: fixed sides of the triangle [m] (joint centre to the two cylinder pins).
        d_m: cylinder length at zero stroke [m].
        angle_at_zero_rad: triangle angle theta_c [rad] when the joint is at its zero.
        direction: +1 if extending the cylinder turns the joint positive, -1 otherwise.
    """

    a_m: float
    b_m: float
    d_m: float
    angle_at_zero_rad: float
    direction: float = 1.0


@dataclass(frozen=True)
class DriveSpec:
    """One valve, its actuator and the coupling to one joint (one ``[joints.NAME]`` table).

    Attributes:
        name: the joint (or "gripper").
        drive: "motor" (rotary, through a gear ratio), "cylinder" (linkage on a revolute joint) or
            "linear_cylinder" (directly on a prismatic joint).
        displacement: motor displacement [m^3/rad] or piston area [m^2].
        gear_ratio: motor radians per joint radian (1 for linear cylinders; unused by a linkage).
        stroke_m: cylinder stroke [m] (None for motors).
        linkage: the triangle of a "cylinder" drive, else None.
        line_volume_m3: oil in the hoses between valve and actuator [m^3].
        area_gradient_m: valve orifice area per spool travel, w [m].
        spool_stroke_m: spool travel at full signal [m].
        discharge_coefficient: orifice Cd [-].
        leakage_m3_per_s_pa: total leakage coefficient C_t [m^3/(s Pa)].
        damping: viscous friction at the joint [N m s/rad] or [N s/m].
        spool_time_constant_s: first-order valve lag [s] (0: the spool follows the signal instantly).
        ramp_time_s: the valve amplifier's ramp: the least time [s] for a full 0 -> 1 spool travel (0: none).
        supply_pressure_pa: P_s [Pa]; relief_pressure_pa: port relief cracking pressure [Pa] (inf: none).
        bulk_modulus_pa, density_kgpm3: fluid properties.
    """

    name: str
    drive: str
    displacement: float
    gear_ratio: float
    stroke_m: float | None
    linkage: Linkage | None
    line_volume_m3: float
    area_gradient_m: float
    spool_stroke_m: float
    discharge_coefficient: float
    leakage_m3_per_s_pa: float
    damping: float
    spool_time_constant_s: float
    ramp_time_s: float
    supply_pressure_pa: float
    relief_pressure_pa: float
    bulk_modulus_pa: float
    density_kgpm3: float

    @property
    def total_volume_m3(self) -> float:
        """V_t: both chambers plus lines [m^3] (a motor's chambers hold about one revolution's displacement)."""
        chambers = 2.0 * math.pi * self.displacement if self.drive == "motor" else self.displacement * self.stroke_m
        return chambers + self.line_volume_m3

    @property
    def flow_gain_m3ps(self) -> float:
        """No-load flow at full spool, Cd w x_v,max sqrt(P_s / rho) [m^3/s] (the simple model's k_v)."""
        return (self.discharge_coefficient * self.area_gradient_m * self.spool_stroke_m
                * math.sqrt(self.supply_pressure_pa / self.density_kgpm3))

    @property
    def capacity(self) -> float:
        """Static force [N] or torque at the actuator [N m] at supply pressure (before the coupling)."""
        return self.supply_pressure_pa * self.displacement


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in over.items():
        out[key] = _merge(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


def load_config(path: Path | None = None) -> dict[str, Any]:
    """The defaults table, with the TOML file at ``path`` (if any) merged over it.

    ``user_joints`` lists the ``[joints.NAME]`` tables the file itself gave (they must name real joints;
    the defaults' tables for the hmm arm are simply unused on other arms).
    """
    with DEFAULTS_PATH.open("rb") as f:
        table = tomllib.load(f)
    if path is None:
        return table
    path = Path(path)
    if not path.is_file():
        what = "is a folder" if path.is_dir() else "does not exist"
        raise ConfigError(f"--hydraulics-config {path} {what}; pass a TOML file (see {DEFAULTS_PATH} for the keys)")
    try:
        with path.open("rb") as f:
            user = tomllib.load(f)
    except UnicodeDecodeError as exc:
        raise ConfigError(f"--hydraulics-config {path} is not UTF-8 text (byte {exc.start}); pass a TOML "
                          "file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"--hydraulics-config {path} is not valid TOML: {exc}") from None
    _check_known(user, table, "", path)
    return _merge(table, user) | {"user_joints": sorted(user.get("joints", {}))}


OPTIONAL_KEYS = {"encoders": ("offset_ticks",), "valve": DRIVE_KEYS}  # valid keys the defaults do not set


def _check_known(user: dict[str, Any], defaults: dict[str, Any], where: str, path: Path) -> None:
    """Refuse keys and tables the defaults do not have (a misspelt ``[encoder]`` would be ignored silently).
    Checked elsewhere: joint names (once the arm is known) and the keys of a joint or the gripper (drive_spec), a
    controller's gains (its signature); the controller names are checked here."""
    if where == "joints":
        return
    for key, value in user.items():
        name = f"{where}.{key}" if where else key
        if key not in defaults:
            if key in OPTIONAL_KEYS.get(where, ()) or where == "gripper":
                continue
            valid = sorted(set(defaults) | set(OPTIONAL_KEYS.get(where, ())))
            close = difflib.get_close_matches(key, valid, n=1)
            hint = f"did you mean {close[0]!r}? " if close else ""
            kind = "table" if isinstance(value, dict) else "key"
            raise ConfigError(f"--hydraulics-config {path}: unknown {kind} [{name}]; {hint}valid here: "
                              f"{', '.join(valid)}")
        if isinstance(value, dict) != isinstance(defaults[key], dict):
            want = "a table" if isinstance(defaults[key], dict) else "a value"
            raise ConfigError(f"--hydraulics-config {path}: [{name}] must be {want} (see {DEFAULTS_PATH.name})")
        if isinstance(value, dict) and where != "controllers":
            _check_known(value, defaults[key], name, path)


def _positive(table: dict[str, Any], key: str, where: str, allow_zero: bool = False) -> float:
    if key not in table:
        raise ConfigError(f"[{where}] needs {key!r} (see {DEFAULTS_PATH.name} for its meaning and units)")
    value = table[key]
    if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ConfigError(f"[{where}] {key} must be a finite number {bound}, got {value!r}")
    return float(value)


def drive_spec(name: str, joint: dict[str, Any], config: dict[str, Any], where: str | None = None,
               extra_keys: tuple[str, ...] = ()) -> DriveSpec:
    """Validate one joint table (merged over ``[valve]``) into a :class:`DriveSpec`.

    ``where`` names the table in messages; ``extra_keys`` are other keys the table may hold.
    """
    where = where or (f"joints.{name}" if name != "gripper" else "gripper")
    unknown = sorted(set(joint) - set(DRIVE_KEYS) - set(extra_keys))
    if unknown:
        raise ConfigError(f"[{where}] has unknown keys {unknown}; valid keys: {', '.join(DRIVE_KEYS + extra_keys)}")
    t = _merge(config["valve"], joint)
    drive = t.get("drive")
    if drive not in DRIVES:
        raise ConfigError(f"[{where}] drive must be one of {', '.join(DRIVES)}, got {drive!r}")
    fluid, supply = config["fluid"], config["supply"]
    ps = _positive(supply, "pressure_pa", "supply")
    relief_ratio = _positive(supply, "relief_ratio", "supply", allow_zero=True)
    if 0 < relief_ratio <= 1:
        raise ConfigError(f"[supply] relief_ratio must be > 1 (relief above supply) or 0 for none, got {relief_ratio}")
    linkage, stroke, ratio = None, None, 1.0
    if drive == "motor":
        displacement = _positive(t, "displacement_m3_per_rad", where)
        ratio = _positive(t, "gear_ratio", where)
    else:
        displacement = _positive(t, "area_m2", where)
        stroke = _positive(t, "stroke_m", where)
        if drive == "cylinder":
            lk = {k: _positive(t, k, where, allow_zero=k == "angle_at_zero_rad") for k in
                  ("a_m", "b_m", "d_m", "angle_at_zero_rad")}
            direction = t.get("direction", 1)
            if direction not in (1, -1):
                raise ConfigError(f"[{where}] direction must be 1 or -1, got {direction!r}")
            linkage = Linkage(lk["a_m"], lk["b_m"], lk["d_m"], lk["angle_at_zero_rad"], float(direction))
    return DriveSpec(
        name=name, drive=drive, displacement=displacement, gear_ratio=ratio, stroke_m=stroke, linkage=linkage,
        line_volume_m3=_positive(t, "line_volume_m3", where, allow_zero=True),
        area_gradient_m=_positive(t, "area_gradient_m", where),
        spool_stroke_m=_positive(t, "spool_stroke_m", where),
        discharge_coefficient=_positive(t, "discharge_coefficient", where),
        leakage_m3_per_s_pa=_positive(t, "leakage_m3_per_s_pa", where, allow_zero=True),
        damping=_positive(t, "damping", where, allow_zero=True),
        spool_time_constant_s=_positive(t, "spool_time_constant_s", where, allow_zero=True),
        ramp_time_s=_positive(t, "ramp_time_s", where, allow_zero=True),
        supply_pressure_pa=ps,
        relief_pressure_pa=relief_ratio * ps if relief_ratio > 0 else math.inf,
        bulk_modulus_pa=_positive(fluid, "bulk_modulus_pa", "fluid"),
        density_kgpm3=_positive(fluid, "density_kgpm3", "fluid"),
    )


def auto_drive(effort: float, speed: float, travel: float | None, config: dict[str, Any]) -> dict[str, Any]:
    """A ``[joints.NAME]`` table for a joint the config does not list, sized from its URDF limits.

    ``[auto_size]`` gives the capacity as a multiple of the URDF effort limit [N m or N] and the no-load
    full-spool speed as a multiple of the URDF velocity limit [rad/s or m/s]: a direct-drive motor on a
    revolute joint (``travel`` None), a linear cylinder of stroke ``travel`` [m] on a prismatic one.
    """
    rule, ps = config["auto_size"], config["supply"]["pressure_pa"]
    valve, rho = config["valve"], config["fluid"]["density_kgpm3"]
    displacement = rule["capacity_per_effort_limit"] * effort / ps
    flow = rule["speed_per_velocity_limit"] * speed * displacement
    w = flow / (valve["discharge_coefficient"] * valve["spool_stroke_m"] * math.sqrt(ps / rho))
    table: dict[str, Any] = {"area_gradient_m": w, "line_volume_m3": rule["line_volume_m3"],
                             "leakage_m3_per_s_pa": rule["leakage_fraction"] * flow / ps}
    if travel is None:
        return table | {"drive": "motor", "displacement_m3_per_rad": displacement, "gear_ratio": 1.0}
    return table | {"drive": "linear_cylinder", "area_m2": displacement, "stroke_m": travel}

"""The building blocks of a study plan: participants, interfaces, tasks, factors, rounds and conditions.

Frozen dataclasses validated at construction; :mod:`app.tools.study.plan` builds them from TOML.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any

from app.core.errors import ConfigError
from drivers import driver_names
from worlds import world_names

NAME = re.compile(r"^[A-Za-z0-9_-]+$")  # names that become file names
RESERVED_FLAGS = ("--world", "--driver", "--record", "--metrics-out", "--commands-out", "--duration")
ORDERS = ("conditions", "interface_blocks")
VIRTUAL_KEYS = ("reaction_delay_ms", "noise_ms", "lapse", "overshoot", "speed_scale")  # virtual.SkillProfile
PROFILE_KEYS = ("id", "trade", "machinery_qualifications", "computer_literacy")


def check_name(kind: str, value: object) -> str:
    if not isinstance(value, str) or not NAME.match(value):
        raise ConfigError(f"{kind} name {value!r} must be letters, digits, '_' or '-' (it names files)")
    return value


def check_flags(where: str, flags: object) -> tuple[str, ...]:
    if not isinstance(flags, list | tuple) or not all(isinstance(f, str) for f in flags):
        raise ConfigError(f"{where}: flags must be a list of strings such as [\"--resolver\", \"dls\"], got {flags!r}")
    for f in flags:
        if f.split("=", 1)[0] in RESERVED_FLAGS:
            raise ConfigError(f"{where}: {f} is set by the study runner; remove it (reserved: "
                              f"{', '.join(RESERVED_FLAGS)}; per-trial caps go in duration_s)")
    return tuple(flags)


def check_number(where: str, value: object, kind: type = float) -> Any:
    if isinstance(value, bool) or not isinstance(value, int | float) or (kind is int and not isinstance(value, int)):
        raise ConfigError(f"{where} must be {'an integer' if kind is int else 'a number'}, got {value!r}")
    return kind(value)


def check_keys(where: str, table: dict[str, Any], allowed: tuple[str, ...]) -> None:
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {', '.join(unknown)}; valid keys: {', '.join(allowed)}")


@dataclass(frozen=True)
class Participant:
    """One operator: the dissertation's profile fields (section 4.7.3) plus any free fields in ``extra``."""

    id: str
    trade: str = ""
    machinery_qualifications: tuple[str, ...] = ()
    computer_literacy: str = ""
    extra: dict[str, Any] = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        check_name("participant", self.id)
        if not isinstance(self.trade, str) or not isinstance(self.computer_literacy, str):
            raise ConfigError(f"participant {self.id}: trade and computer_literacy must be strings")
        if not all(isinstance(q, str) for q in self.machinery_qualifications):
            raise ConfigError(f"participant {self.id}: machinery_qualifications must be a list of strings")

    def profile(self) -> dict[str, Any]:
        """The profile as JSON-ready values."""
        return {"id": self.id, "trade": self.trade, "machinery_qualifications": list(self.machinery_qualifications),
                "computer_literacy": self.computer_literacy, **self.extra}


@dataclass(frozen=True)
class Interface:
    """An operator interface: a driver with its flags; ``virtual`` adjusts virtual participants (dry-run)."""

    name: str
    driver: str
    label: str = ""
    flags: tuple[str, ...] = ()
    virtual: dict[str, float] = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        check_name("interface", self.name)
        if self.driver not in driver_names():
            raise ConfigError(f"interface {self.name}: unknown driver {self.driver!r}; choose one of: "
                              f"{', '.join(driver_names())}")
        bad = sorted(set(self.virtual) - set(VIRTUAL_KEYS))
        if bad:
            raise ConfigError(f"interface {self.name}: unknown virtual key(s) {', '.join(bad)}; valid keys: "
                              f"{', '.join(VIRTUAL_KEYS)}")

    @property
    def title(self) -> str:
        return self.label or self.name


@dataclass(frozen=True)
class Task:
    """A task: a world with its flags and an optional per-trial cap [s] of simulated time."""

    name: str
    world: str
    label: str = ""
    flags: tuple[str, ...] = ()
    duration_s: float | None = None

    def __post_init__(self) -> None:
        check_name("task", self.name)
        if self.world not in world_names():
            raise ConfigError(f"task {self.name}: unknown world {self.world!r}; choose one of: "
                              f"{', '.join(world_names())}")
        if self.duration_s is not None and not self.duration_s > 0:
            raise ConfigError(f"task {self.name}: duration_s must be > 0 seconds, got {self.duration_s!r}")

    @property
    def title(self) -> str:
        return self.label or self.name


@dataclass(frozen=True)
class Factor:
    """An extra within-subject factor: level name -> session flags (e.g. an injected delay)."""

    name: str
    levels: tuple[tuple[str, tuple[str, ...]], ...]

    def __post_init__(self) -> None:
        check_name("factor", self.name)
        if len(self.levels) < 2:
            raise ConfigError(f"factor {self.name}: needs at least two levels, got {len(self.levels)}")
        for level, _ in self.levels:
            check_name(f"factor {self.name} level", level)


@dataclass(frozen=True)
class Round:
    """A round of testing (e.g. Mk I, then the redesigned Mk II): who takes part and interface overrides."""

    name: str
    label: str = ""
    participants: tuple[str, ...] = ()
    interfaces: dict[str, Interface] = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        check_name("round", self.name)

    @property
    def title(self) -> str:
        return self.label or self.name


@dataclass(frozen=True)
class Condition:
    """One cell of the design: an interface on a task at one level of each factor."""

    interface: str
    task: str
    levels: tuple[tuple[str, str], ...] = ()  # (factor, level)

    @property
    def id(self) -> str:
        return "+".join([self.interface, self.task, *(f"{f}={lv}" for f, lv in self.levels)])

    @property
    def within(self) -> str:
        """The condition without its interface (the cell interfaces are compared in)."""
        return "+".join([self.task, *(f"{f}={lv}" for f, lv in self.levels)])

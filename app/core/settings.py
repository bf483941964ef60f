"""Typed settings: frozen dataclasses whose fields declare their command-line flag, unit and valid range.

A field made with :func:`setting` carries a :class:`Flag`. :class:`Settings` checks every such field at
construction (numbers finite and in range, names among their choices) and names the *flag* in the one-line error
(``--phone-watchdog must be a finite number of seconds in (0, 5], got inf``), so a value is validated in one
place whether it came from the command line, a test or a benchmark. ``app.cli.flags`` turns the same fields into
argparse arguments, so a plugin adds a flag in one place: its settings class.

    @dataclass(frozen=True)
    class PhoneConfig(Settings):
        TITLE = "phone driver"
        watchdog_s: float = setting(0.25, "--phone-watchdog", "no motion after this long without a reading",
                                    unit="s", gt=0, le=5)
"""

from __future__ import annotations

import functools
import math
import types
import typing
from collections.abc import Callable
from dataclasses import MISSING, Field, dataclass, field, fields
from typing import Any, ClassVar

from app.core.errors import ConfigError

UNIT_WORDS = {"s": "seconds", "ms": "milliseconds", "m": "metres", "rad": "radians", "kg": "kilograms",
              "N": "newtons", "deg": "degrees"}


UNSET: Any = type("Unset", (), {"__repr__": lambda self: "UNSET"})()  # Flag.cli_default when it is the field's


def _num(x: float) -> str:
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e15 else f"{x:g}"


@dataclass(frozen=True)
class Flag:
    """How a settings field appears on the command line and which values it accepts.

    Attributes:
        name: the flag (``--phone-watchdog``), or "" for a field with no flag (errors then name the field).
        help: one line for ``--help`` (the default is appended).
        unit: SI unit of a number ("s", "Hz", "m", "rad/s", ...), for help and errors.
        gt, ge, lt, le: exclusive / inclusive bounds of a number (each element of a tuple of numbers).
        choices: the valid values of a string.
        aliases: old spellings, still accepted with a deprecation line on stderr.
        metavar: the value's placeholder in ``--help``.
        parse: text -> value for types argparse cannot infer (tuples of numbers use comma-separated text).
        cli_default: the value when the flag is absent, where the command line differs from the field default
            (the CLI runs interactive unless ``--headless``). A bool flag stores the opposite of its default.
    """

    name: str = ""
    help: str = ""
    unit: str = ""
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    choices: tuple[str, ...] = ()
    aliases: tuple[str, ...] = ()
    metavar: str | None = None
    parse: Callable[[str], Any] | None = None
    cli_default: Any = UNSET

    def describe(self, integer: bool = False) -> str:
        """What a valid value is, e.g. "a finite number of seconds in (0, 5]" or "one of: unit, seed"."""
        if self.choices:
            return f"one of: {', '.join(self.choices)}"
        what = "an integer" if integer else "a finite number"
        if self.unit:
            what += f" of {UNIT_WORDS[self.unit]}" if self.unit in UNIT_WORDS else f" [{self.unit}]"
        low = (self.gt, "(") if self.gt is not None else (self.ge, "[") if self.ge is not None else None
        high = (self.lt, ")") if self.lt is not None else (self.le, "]") if self.le is not None else None
        if low and high:
            if integer and low[1] == "[" and high[1] == "]":
                return f"{what} in {_num(low[0])}..{_num(high[0])}"
            return f"{what} in {low[1]}{_num(low[0])}, {_num(high[0])}{high[1]}"
        if low:
            return f"{what} {'>' if low[1] == '(' else '>='} {_num(low[0])}"
        if high:
            return f"{what} {'<' if high[1] == ')' else '<='} {_num(high[0])}"
        return what

    def accepts(self, value: float) -> bool:
        """True when the number ``value`` is finite and within the bounds."""
        return (math.isfinite(value) and (self.gt is None or value > self.gt) and (self.ge is None or value >= self.ge)
                and (self.lt is None or value < self.lt) and (self.le is None or value <= self.le))


def setting(default: Any = MISSING, flag: str = "", help: str = "", *, default_factory: Any = MISSING,
            **options: Any) -> Any:
    """A settings field: its default (written here once) and its :class:`Flag` (``options`` are Flag fields)."""
    meta = {"flag": Flag(flag, help, **options)}
    if default_factory is not MISSING:
        return field(default_factory=default_factory, metadata=meta)
    return field(default=default, metadata=meta)


def flag_of(cls: type, name: str) -> Flag | None:
    """The Flag of field ``name`` of the settings class ``cls`` (None for a field made without :func:`setting`)."""
    for f in fields(cls):
        if f.name == name:
            return f.metadata.get("flag")
    raise AttributeError(f"{cls.__name__} has no field {name!r}")


def label(obj: object, name: str) -> str:
    """How messages name field ``name`` of ``obj``: its flag, else the field name."""
    flag = flag_of(type(obj), name)
    return flag.name if flag is not None and flag.name else name


def _check(obj: object, name: str, flag: Flag, value: Any) -> None:
    if value is None or isinstance(value, Settings):
        return
    if flag.choices:
        if str(getattr(value, "value", value)) not in flag.choices:
            raise ConfigError(f"{label(obj, name)} must be {flag.describe()}, got {value!r}")
        return
    if isinstance(value, bool) or not isinstance(value, int | float | tuple):
        return
    numbers = value if isinstance(value, tuple) else (value,)
    integer = all(isinstance(v, int) and not isinstance(v, bool) for v in numbers)
    for v in numbers:
        if isinstance(v, bool) or not isinstance(v, int | float) or not flag.accepts(float(v)):
            raise ConfigError(f"{label(obj, name)} must be {flag.describe(integer)}, got {value!r}")


class Settings:
    """Base of every settings dataclass: validates each :func:`setting` field (module docstring).

    Subclasses are ``@dataclass(frozen=True)``; cross-field checks go in ``__post_init__`` after
    ``super().__post_init__()``. ``TITLE`` heads the flags' group in ``--help``.
    """

    TITLE: ClassVar[str] = ""

    def __post_init__(self) -> None:
        for f in fields(self):  # type: ignore[arg-type]
            flag = f.metadata.get("flag")
            if flag is not None:
                _check(self, f.name, flag, getattr(self, f.name))


def resolve_config(kind: str, name: str, config_class: type | None, value: object | None) -> object | None:
    """The settings a plugin gets: ``value``, or its defaults when None; ConfigError for another class."""
    if config_class is None:
        if value is not None:
            raise ConfigError(f"{kind} {name!r} takes no settings, got a {type(value).__name__}")
        return None
    if value is None:
        return config_class()
    if not isinstance(value, config_class):
        raise ConfigError(f"{kind} {name!r} takes a {config_class.__name__}, got a {type(value).__name__}")
    return value


def _strip_optional(tp: Any) -> Any:
    if isinstance(tp, types.UnionType) or typing.get_origin(tp) is typing.Union:
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return args[0] if len(args) == 1 else tp
    return tp


@functools.cache
def _fields(cls: type[Settings]) -> tuple[tuple[Field, Any, Flag | None], ...]:
    """(field, type without Optional, its Flag or None) of every field of ``cls``."""
    hints = typing.get_type_hints(cls)
    return tuple((f, _strip_optional(hints[f.name]), f.metadata.get("flag")) for f in fields(cls))


def _nested(tp: Any) -> bool:
    return isinstance(tp, type) and issubclass(tp, Settings)


def walk(cls: type[Settings]) -> list[tuple[type[Settings], str, Flag, Any]]:
    """(settings class, field name, flag, value type) of every command-line field of ``cls``, nested included."""
    out = []
    for f, tp, flag in _fields(cls):
        if _nested(tp):
            out += walk(tp)
        elif flag is not None and flag.name:
            out.append((cls, f.name, flag, tp))
    return out


def flag_names(cls: type[Settings]) -> list[str]:
    """Every flag and alias of ``cls`` (nested classes included)."""
    return [name for _, _, flag, _ in walk(cls) for name in (flag.name, *flag.aliases)]

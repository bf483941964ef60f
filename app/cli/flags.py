"""Command-line flags generated from settings dataclasses (:mod:`app.core.settings`), and back.

:func:`add_settings` adds one argparse argument per :func:`~app.core.settings.setting` field of a settings class
(nested settings classes get their own group), each old spelling as a hidden alias that still works and prints
one deprecation line on stderr. :func:`build_settings` turns the parsed values into the settings object, whose
``__post_init__`` validates them. No argparse Namespace leaves ``app/cli``.
"""

from __future__ import annotations

import argparse
import contextlib
import enum
import sys
import typing
from collections.abc import Callable, Sequence
from dataclasses import MISSING, Field
from pathlib import Path
from typing import Any

from app.core.settings import UNSET, Flag, Settings, _fields, _nested

SCALARS: dict[type, Callable[[str], Any]] = {int: int, float: float, str: str, Path: Path}
METAVARS = {"s": "S", "ms": "MS", "Hz": "HZ", "m": "M", "rad": "RAD", "m/s": "M_S", "rad/s": "RAD_S", "kg": "KG"}
TYPE_METAVARS: dict[type, str] = {int: "N", float: "X", str: "TEXT", Path: "FILE"}


def dest_of(flag: Flag) -> str:
    """The argparse destination of a flag: its name without dashes (``--phone-watchdog`` -> ``phone_watchdog``)."""
    return flag.name.lstrip("-").replace("-", "_")


def _numbers(kind: Callable[[str], Any]) -> Callable[[str], tuple]:
    def parse(text: str) -> tuple:
        try:
            return tuple(kind(v) for v in text.split(","))
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None
    return parse


def _enum(cls: type[enum.Enum]) -> Callable[[str], enum.Enum]:
    def parse(text: str) -> enum.Enum:
        try:
            return cls(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected one of: {', '.join(str(m.value) for m in cls)}, "
                                             f"got {text!r}") from None
    return parse


def _reported(parse: Callable[[str], Any]) -> Callable[[str], Any]:
    """``parse`` with its ValueError message shown by argparse as it is."""
    def run(text: str) -> Any:
        try:
            return parse(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    return run


def _parser(flag: Flag, tp: Any) -> Callable[[str], Any]:
    """text -> value for a field of type ``tp`` (optional stripped)."""
    if flag.parse is not None:
        return _reported(flag.parse)
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        return _enum(tp)
    if typing.get_origin(tp) is tuple:
        return _numbers(SCALARS[typing.get_args(tp)[0]])
    return SCALARS[tp]


def _default(f: Field, flag: Flag) -> Any:
    if flag.cli_default is not UNSET:
        return flag.cli_default
    return f.default_factory() if f.default is MISSING else f.default


def _shown(value: Any) -> str:
    if isinstance(value, enum.Enum):
        return str(value.value)
    if isinstance(value, tuple):
        return ",".join(f"{v:g}" if isinstance(v, float) else str(v) for v in value)
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, Path) and value.is_absolute():
        with contextlib.suppress(ValueError):
            return str(value.relative_to(Path.cwd()))
    return str(value)


def _metavar(flag: Flag, tp: Any) -> str:
    if flag.choices:
        return "{" + ",".join(flag.choices) + "}"
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        return "{" + ",".join(str(m.value) for m in tp) + "}"
    return METAVARS.get(flag.unit) or TYPE_METAVARS.get(tp, "VALUE")


class _Store(argparse.Action):
    """Stores the value (or ``const`` for a switch); an old spelling prints one deprecation line on stderr."""

    def __init__(self, option_strings: Sequence[str], dest: str, current: str = "", **kwargs: Any) -> None:
        self.current = current
        super().__init__(option_strings, dest, **kwargs)

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any,
                 option_string: str | None = None) -> None:
        if option_string is not None and option_string != self.current:
            print(f"warning: {option_string} is deprecated; use {self.current}", file=sys.stderr)
        setattr(namespace, self.dest, self.const if self.nargs == 0 else values)


def _add(group: argparse._ArgumentGroup, f: Field, flag: Flag, base: Any) -> None:
    default = _default(f, flag)
    if base is bool:
        kwargs: dict[str, Any] = {"nargs": 0, "const": not default}
        text = flag.help
    else:
        kwargs = {"type": _parser(flag, base), "metavar": flag.metavar or _metavar(flag, base)}
        text = flag.help
        if "(default" not in text and default not in (None, ""):
            text += f" (default {_shown(default)})"
        if flag.unit and f"[{flag.unit}]" not in text:
            head, sep, tail = text.partition(" (default")
            text = f"{head} [{flag.unit}]{sep}{tail}"
    text = text.replace("%", "%%")
    group.add_argument(flag.name, dest=dest_of(flag), default=default, help=text, action=_Store,
                       current=flag.name, **kwargs)
    for alias in flag.aliases:
        group.add_argument(alias, dest=dest_of(flag), default=argparse.SUPPRESS, help=argparse.SUPPRESS,
                           action=_Store, current=flag.name, **kwargs)


def add_settings(parser: argparse.ArgumentParser, cls: type[Settings], title: str = "",
                 group: argparse._ArgumentGroup | None = None) -> None:
    """Add the flags of ``cls`` (and of its nested settings classes) to ``parser`` in a group titled ``title``
    (default ``cls.TITLE``; a nested class without a title joins its parent's group); fields without a flag are
    not on the command line."""
    if group is None or cls.TITLE or title:
        group = parser.add_argument_group(title or cls.TITLE or None)
    for f, tp, flag in _fields(cls):
        if _nested(tp):
            add_settings(parser, tp, group=group)
        elif flag is not None and flag.name:
            _add(group, f, flag, tp)


def settings_values(cls: type[Settings], args: argparse.Namespace) -> dict[str, Any]:
    """Constructor arguments of ``cls`` from parsed flags (nested settings built; fields without flags left out)."""
    values: dict[str, Any] = {}
    for f, tp, flag in _fields(cls):
        if _nested(tp):
            values[f.name] = build_settings(tp, args)
        elif flag is not None and flag.name and hasattr(args, dest_of(flag)):
            values[f.name] = getattr(args, dest_of(flag))
    return values


def build_settings(cls: type[Settings], args: argparse.Namespace, **overrides: Any) -> Any:
    """``cls`` from parsed flags (validated by its ``__post_init__``); ``overrides`` replace fields."""
    return cls(**(settings_values(cls, args) | overrides))

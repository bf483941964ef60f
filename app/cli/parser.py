"""The session's command line, parsed in two phases so that only the chosen plugins are imported.

Phase one reads ``--world``, ``--driver`` and ``--actuators`` (nothing else is known yet). Phase two builds the
full parser: the session's flags (generated from :class:`~app.core.config.SessionConfig`) plus the flags of
the chosen world, driver and actuator backend (generated from their settings classes). So ``python main.py
--help`` imports no physics, kinematics, recording or rendering library, and ``--driver gamepad --help`` imports
the gamepad driver's package and no other driver. A flag of a plugin that was not chosen is an error that names
its plugin. The result is a validated SessionConfig; no argparse Namespace leaves this package.
"""

from __future__ import annotations

import argparse
from dataclasses import MISSING, fields
from typing import Any

from app.actuation.actuators import ACTUATORS
from app.actuation.controllers import CONTROLLERS
from app.cli.flags import add_settings, build_settings, settings_values
from app.control.resolvers import RESOLVERS
from app.core.config import SessionConfig
from app.core.errors import ConfigError
from app.core.registry import Registry
from app.core.settings import flag_names, flag_of
from drivers import DRIVERS
from worlds import WORLDS

# SessionConfig field choosing the plugin -> (its registry, the SessionConfig field holding its settings)
PLUGIN_FIELDS: dict[str, tuple[Registry, str]] = {
    "world": (WORLDS, "world_config"),
    "driver": (DRIVERS, "driver_config"),
    "actuators": (ACTUATORS, "actuator_config"),
}
# every SessionConfig field naming a registered plugin -> its registry (listed in the epilog, checked at parse)
NAMED: dict[str, Registry] = {"resolver": RESOLVERS, "controller": CONTROLLERS,
                              **{name: registry for name, (registry, _) in PLUGIN_FIELDS.items()}}


def _default(name: str) -> Any:
    field = next(f for f in fields(SessionConfig) if f.name == name)
    return field.default if field.default is not MISSING else field.default_factory()


def choices(argv: list[str]) -> dict[str, str]:
    """Phase one: the chosen world, driver and actuator backend (defaults where not given)."""
    p = argparse.ArgumentParser(prog="python main.py", add_help=False, allow_abbrev=False)
    for name in PLUGIN_FIELDS:
        p.add_argument(flag_of(SessionConfig, name).name, dest=name, default=_default(name))
    known, _ = p.parse_known_args(argv)
    return {name: getattr(known, name) for name in PLUGIN_FIELDS}


def _plugin_title(cls: type, flag: str, name: str) -> str:
    return f"{cls.TITLE or name} ({flag} {name})"


def build_parser(chosen: dict[str, str] | None = None, subcommands: tuple[str, ...] = ()) -> argparse.ArgumentParser:
    """Phase two: the session flags and those of the ``chosen`` plugins (field -> name; default: the defaults);
    ``subcommands`` are named in the description. Unknown plugin names raise UnknownNameError."""
    chosen = {name: _default(name) for name in PLUGIN_FIELDS} | (chosen or {})
    listing = "; ".join(f"{flag_of(SessionConfig, n).name}: {', '.join(r.names())}" for n, r in NAMED.items())
    p = argparse.ArgumentParser(
        prog="python main.py", allow_abbrev=False,
        description="Teleoperate a simulated 7-axis hydraulic manipulator." + (
            " Subcommands (each with --help): " + ", ".join(f"'{n} ...'" for n in subcommands) if subcommands else ""),
        epilog=f"{listing}. Flags of another world, driver or actuator backend: add it, e.g. python main.py "
        "--driver phone --help.")
    add_settings(p, SessionConfig, title="session")
    for name, (registry, _) in PLUGIN_FIELDS.items():
        cls = registry.config_class(chosen[name])
        if cls is not None:
            add_settings(p, cls, title=_plugin_title(cls, flag_of(SessionConfig, name).name, chosen[name]))
    return p


def _owner(flag: str, chosen: dict[str, str]) -> tuple[str, str] | None:
    """(selector flag, plugin) when ``flag`` belongs to a plugin other than the chosen ones, e.g. ("--driver",
    "phone"); imports the other plugins' settings modules, only on this error path."""
    for name, (registry, _) in PLUGIN_FIELDS.items():
        for other in registry.names():
            cls = registry.config_class(other) if other != chosen[name] else None
            if cls is not None and flag in flag_names(cls):
                return flag_of(SessionConfig, name).name, other
    return None


def _reject(parser: argparse.ArgumentParser, unknown: list[str], chosen: dict[str, str]) -> None:
    """Refuse flags the parser does not know: one of an unchosen plugin is named as such."""
    selectors = {flag_of(SessionConfig, name).name: chosen[name] for name in PLUGIN_FIELDS}
    for token in unknown:
        flag = token.split("=", 1)[0]
        found = _owner(flag, chosen) if flag.startswith("--") else None
        if found is not None:
            selector, other = found
            raise ConfigError(f"{flag} is a flag of {selector} {other}, but this session runs {selector} "
                              f"{selectors[selector]}; add {selector} {other} or drop {flag}")
    parser.error(f"unrecognized arguments: {' '.join(unknown)}")


def parse_config(argv: list[str], subcommands: tuple[str, ...] = ()) -> SessionConfig:
    """The validated SessionConfig of a session command line (``--help`` prints help and exits)."""
    chosen = choices(argv)
    parser = build_parser(chosen, subcommands)
    args, unknown = parser.parse_known_args(argv)
    if unknown:
        _reject(parser, unknown, chosen)
    values = settings_values(SessionConfig, args)
    if values["duration_s"] is None and values["headless"]:
        values["duration_s"] = _default("duration_s")  # headless runs are capped; interactive ones run on
    for name, (registry, config_field) in PLUGIN_FIELDS.items():
        cls = registry.config_class(values[name])
        values[config_field] = None if cls is None else build_settings(cls, args)
    for name, registry in NAMED.items():
        registry.require(values[name])
    return SessionConfig(**values)

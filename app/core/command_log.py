"""The operator-command log: every OperatorCommand a session consumed, one JSON line per control tick.

Written next to the recording (``REC.rrd`` -> ``REC.commands.jsonl``, or ``--commands-out FILE``) and read
back by ``--driver replay``. Line 1 is a header (format, version, rates, the driver's ``stale_after_s``,
the session's plugins); then one line per tick: ``{"t": tick start [s], "c": command}`` plus ``"h": health``
whenever the driver's health state changed. Floats are written with Python's shortest round-trip repr,
so the replayed commands equal the recorded ones bit for bit. Each line is written with one unbuffered
``os.write`` (a killed session keeps every tick it finished; nothing of the loop waits on a flush).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from app.core.command import OperatorCommand
from app.core.errors import ConfigError, HmmError

FORMAT, VERSION = "hmm-commands", 1  # the header of every log (see module docstring)
DEFAULTS = OperatorCommand(timestamp_s=0.0)


def command_to_dict(cmd: OperatorCommand) -> dict[str, Any]:
    """The command's fields that differ from the defaults (``timestamp_s`` always)."""
    out: dict[str, Any] = {"ts": cmd.timestamp_s}
    for name in ("enable", "mode", "twist", "frame", "jog", "joint_targets", "gripper", "speed_scale", "source"):
        value = getattr(cmd, name)
        if value != getattr(DEFAULTS, name):
            out[name] = value.value if hasattr(value, "value") else value
    return out


def command_from_dict(data: dict[str, Any]) -> OperatorCommand:
    """Inverse of :func:`command_to_dict` (validated by OperatorCommand)."""
    fields = {k: v for k, v in data.items() if k != "ts"}
    for name in ("twist", "jog", "joint_targets"):
        if fields.get(name) is not None:
            fields[name] = tuple(float(v) for v in fields[name])
    return OperatorCommand(timestamp_s=float(data["ts"]), **fields)


def default_log_path(record_path: Path) -> Path:
    """``REC.rrd`` -> ``REC.commands.jsonl``."""
    return record_path.with_suffix(".commands.jsonl")


@dataclass(frozen=True)
class CommandLog:
    """A command log read back: header, tick start times [s] (T,), commands and health states (T each)."""

    header: dict[str, Any]
    times: np.ndarray
    commands: tuple[OperatorCommand, ...]
    health: tuple[str, ...]


def resolve_log_path(path: Path) -> Path:
    """A command log path from ``path`` (a .jsonl log, or a .rrd whose log sits next to it)."""
    if path.suffix == ".rrd":
        path = default_log_path(path)
    if not path.is_file():
        what = "is a folder" if path.is_dir() else "does not exist"
        raise ConfigError(f"command log {path} {what}; pass the .commands.jsonl a recorded session wrote "
                          "next to its .rrd (sessions write it with --record or --commands-out)")
    return path


def read_log(path: Path) -> CommandLog:
    """Parse a command log (a truncated last line from a killed session is ignored); ConfigError names the line."""
    path = resolve_log_path(Path(path))
    try:
        lines = path.read_bytes().decode("utf-8").splitlines()
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path} is not a command log (not UTF-8 text at byte {exc.start}); pass the "
                          ".commands.jsonl a recorded session wrote") from None
    try:
        header = json.loads(lines[0])
    except (IndexError, json.JSONDecodeError):
        raise ConfigError(f"{path} is not a command log: its first line is not a JSON header") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT or header.get("version") != VERSION:
        found = header if not isinstance(header, dict) else (header.get("format"), header.get("version"))
        raise ConfigError(f"{path}: header {found!r} is not format {FORMAT!r} version {VERSION}; pass a "
                          "command log a session of this version wrote")
    times, commands, health, state = [], [], [], "ok"
    for number, text in enumerate(lines[1:], start=2):
        try:
            entry = json.loads(text)
        except json.JSONDecodeError:
            if number == len(lines):  # the session was killed mid-write
                break
            raise ConfigError(f"{path}:{number}: not a JSON line; the log is damaged (re-record the session)") from None
        try:
            state = str(entry.get("h", state))
            times.append(float(entry["t"]))
            commands.append(command_from_dict(entry["c"]))
        except (AttributeError, KeyError, TypeError, ValueError, HmmError) as exc:
            raise ConfigError(f"{path}:{number}: not a command line ({type(exc).__name__}: {exc}); "
                              "the log is damaged (re-record the session)") from None
        health.append(state)
    return CommandLog(header, np.asarray(times), tuple(commands), tuple(health))

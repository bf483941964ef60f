"""Sweep specs: a TOML file naming a base session and the settings to vary, parsed into runs with stable keys.

Tables of a spec (format in docs/sweeps.md)::

    [sweep]                  # optional
    record = false           # also write each run's Rerun recording (RUN/session.rrd)
    timeout_s = 600          # wall-clock limit of one run [s]
    [base]                   # session flags every run gets (name without "--"; true = a switch)
    world = "pin_place"
    [axes]                   # the product of these lists ...
    resolver = ["seed", "dls"]
    [[runs]]                 # ... or an explicit list of runs (each overrides [base]); not both

A string value that names an existing file (absolute, or relative to the spec's folder) is an input file: it is
copied into the run's folder and its content, not its path, goes into the run key. The key of a run is a hash of
its full settings, so a re-run of the same spec finds the runs it already finished.
"""

from __future__ import annotations

import difflib
import hashlib
import itertools
import json
import math
import re
import tomllib
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from app.core.errors import ConfigError

RESERVED = ("commands-out", "gui", "headless", "metrics-out", "no-progress", "record", "viewer")  # set by the sweep
DRIVERS = ("replay", "scripted")  # the drivers that run unattended
TABLES = ("axes", "base", "runs", "sweep")
OPTIONS = ("record", "timeout_s")
_FLAG = re.compile(r"^[a-z][a-z0-9-]*$")


@dataclass(frozen=True)
class InputFile:
    """A file a run reads (``--hydraulics-config``, ``--replay-from``), copied into ``RUN/inputs/DIGEST/NAME``."""

    source: Path  # absolute
    sha256: str  # hex digest of its content
    text: str = ""  # as the spec wrote it (the table shows this)

    @property
    def relative(self) -> str:
        """Its path inside the run folder."""
        return f"inputs/{self.sha256[:12]}/{self.source.name}"


Value = str | int | float | bool | InputFile


@dataclass(frozen=True)
class Run:
    """One session of a sweep: its position in the spec, its flags, and whether it is recorded."""

    index: int
    settings: tuple[tuple[str, Value], ...]  # (flag without "--", value), in spec order
    record: bool = False

    def __post_init__(self) -> None:
        names = [name for name, _ in self.settings]
        if len(set(names)) != len(names):
            raise ConfigError(f"run {self.index} sets a flag twice: {names}; give each flag once")

    @property
    def key(self) -> str:
        """12 hex digits of the SHA-256 of the full settings (input files by content) and the record option."""
        canon = {name: {"sha256": v.sha256} if isinstance(v, InputFile) else v
                 for name, v in sorted(self.settings)}
        text = json.dumps({"settings": canon, "record": self.record}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:12]

    def value(self, flag: str) -> Value | None:
        """The value this run gives ``flag`` (None: not set)."""
        return dict(self.settings).get(flag)

    def args(self) -> list[tuple[str, bool]]:
        """The session flags as (text, relative to the run folder) pairs; false switches are left out."""
        out: list[tuple[str, bool]] = []
        for name, v in self.settings:
            if v is False:
                continue
            out.append((f"--{name}", False))
            if isinstance(v, InputFile):
                out.append((v.relative, True))
            elif v is not True:
                out.append((str(v), False))
        return out


@dataclass(frozen=True)
class SweepSpec:
    """A parsed spec: its runs in order (product of the axes, axis order as written, or the explicit list)."""

    path: Path
    runs: tuple[Run, ...]
    axes: tuple[str, ...]  # the varied flags, in spec order
    timeout_s: float = 600.0

    def __post_init__(self) -> None:
        if not self.runs:
            raise ConfigError(f"{self.path}: the sweep has no runs; give every axis at least one value")
        if not (self.timeout_s > 0 and math.isfinite(self.timeout_s)):
            raise ConfigError(f"{self.path}: [sweep] timeout_s must be a positive number of seconds")
        seen: dict[str, int] = {}
        for run in self.runs:
            if run.key in seen:
                raise ConfigError(f"{self.path}: runs {seen[run.key]} and {run.index} have the same settings; "
                                  "remove one (or vary --seed)")
            seen[run.key] = run.index

    def check_flags(self, valid: Iterable[str]) -> None:
        """Raise ConfigError naming the closest valid flags for any flag the session parser does not know."""
        valid = sorted(set(valid) - set(RESERVED))
        for run in self.runs:
            for name, _ in run.settings:
                if name not in valid:
                    near = difflib.get_close_matches(name, valid, n=3) or valid
                    raise ConfigError(f"{self.path}: {name!r} is not a session flag; did you mean: {', '.join(near)}")


def _flag(name: str, where: str) -> str:
    flag = name.removeprefix("--").replace("_", "-")
    if not _FLAG.match(flag):
        raise ConfigError(f"{where}: {name!r} is not a flag name; write it as in the CLI without '--' (inject-delay)")
    if flag in RESERVED:
        raise ConfigError(f"{where}: {flag!r} is set by the sweep itself (reserved: {', '.join(RESERVED)}); remove it")
    return flag


def _value(raw: object, flag: str, where: str, folder: Path) -> Value:
    if isinstance(raw, list) and raw and all(isinstance(v, int | float) and not isinstance(v, bool) for v in raw):
        return ",".join(str(v) for v in raw)  # e.g. home = [0.0, 0.3, ...] -> "0.0,0.3,..."
    if isinstance(raw, float) and not math.isfinite(raw):
        raise ConfigError(f"{where}: {flag} = {raw} is not finite; give a finite number")
    if isinstance(raw, str):
        path = Path(raw).expanduser()
        path = path if path.is_absolute() else folder / path
        if path.is_file():
            return InputFile(path.resolve(), hashlib.sha256(path.read_bytes()).hexdigest(), raw)
        return raw
    if isinstance(raw, bool | int | float):
        return raw
    raise ConfigError(f"{where}: {flag} = {raw!r}; a value must be a string, number, boolean or list of numbers")


def _table(raw: object, where: str, folder: Path) -> dict[str, Value]:
    if not isinstance(raw, dict):
        raise ConfigError(f"{where} must be a table of flag = value")
    return {_flag(k, where): _value(v, k, f"{where}.{k}", folder) for k, v in raw.items()}


def _axes(raw: object, where: str, folder: Path) -> dict[str, list[Value]]:
    if not isinstance(raw, dict) or not raw:
        raise ConfigError(f"{where} must be a table of flag = [values, ...] with at least one axis")
    out: dict[str, list[Value]] = {}
    for k, values in raw.items():
        if not isinstance(values, list) or not values:
            raise ConfigError(f"{where}.{k} must be a non-empty list of values, e.g. {k} = [0, 1]")
        out[_flag(k, where)] = [_value(v, k, f"{where}.{k}[{i}]", folder) for i, v in enumerate(values)]
    return out


def parse_spec(data: dict, path: Path) -> SweepSpec:
    """Validate a spec's TOML tables (``path`` names it in errors; relative input files are found beside it)."""
    folder = path.resolve().parent
    unknown = sorted(set(data) - set(TABLES))
    if unknown:
        raise ConfigError(f"{path}: unknown table(s) {unknown}; a spec has: {', '.join(TABLES)}")
    options = data.get("sweep", {})
    if not isinstance(options, dict) or set(options) - set(OPTIONS):
        raise ConfigError(f"{path}: [sweep] takes only: {', '.join(OPTIONS)}")
    record = options.get("record", False)
    if not isinstance(record, bool):
        raise ConfigError(f"{path}: [sweep] record must be true or false")
    base = _table(data.get("base", {}), f"{path} [base]", folder)
    if ("axes" in data) == ("runs" in data):
        raise ConfigError(f"{path}: give [axes] (their product is swept) or [[runs]] (an explicit list), one of them")
    if "axes" in data:
        axes = _axes(data["axes"], f"{path} [axes]", folder)
        both = sorted(set(axes) & set(base))
        if both:
            raise ConfigError(f"{path}: {both} set in [base] and [axes]; keep each flag in one of them")
        entries = [dict(zip(axes, combo, strict=True)) for combo in itertools.product(*axes.values())]
    else:
        if not isinstance(data["runs"], list) or not data["runs"]:
            raise ConfigError(f"{path}: [[runs]] must be a non-empty array of tables")
        entries = [_table(r, f"{path} [[runs]] #{i}", folder) for i, r in enumerate(data["runs"])]
    varied = tuple(dict.fromkeys(k for e in entries for k in e))
    runs = []
    for i, entry in enumerate(entries):
        settings = {**base, **entry}
        driver = settings.get("driver", "scripted")
        if driver not in DRIVERS:
            raise ConfigError(f"{path}: run {i} uses driver {driver!r}; sweeps run unattended, choose one of: "
                              f"{', '.join(DRIVERS)}")
        if driver == "replay" and "replay-from" not in settings:
            raise ConfigError(f"{path}: run {i} replays but names no command log; set replay-from = 'X.commands.jsonl'")
        runs.append(Run(i, tuple(settings.items()), record))
    timeout = options.get("timeout_s", 600.0)
    if isinstance(timeout, bool) or not isinstance(timeout, int | float):
        raise ConfigError(f"{path}: [sweep] timeout_s must be a number of seconds, got {timeout!r}")
    return SweepSpec(path, tuple(runs), varied, float(timeout))


def load_spec(path: Path) -> SweepSpec:
    """Read and validate the spec file at ``path``."""
    if not path.is_file():
        what = "is a folder" if path.is_dir() else "does not exist"
        raise ConfigError(f"sweep spec {path} {what}; pass a spec file (see docs/sweeps.md)")
    try:
        data = tomllib.loads(path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise ConfigError(f"sweep spec {path} is not UTF-8 text (byte {exc.start}); pass a TOML spec") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path} is not valid TOML ({exc}); fix the line it names") from None
    return parse_spec(data, path)

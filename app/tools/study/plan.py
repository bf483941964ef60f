"""A study plan (TOML): participants, interfaces x tasks (x factors) = conditions, rounds; read and validated.

The file format is described in docs/study.md; docs/examples/dissertation-study.toml is a worked example. Every
table becomes a frozen dataclass checked in ``__post_init__`` (:mod:`app.tools.study.entities`); a wrong key or
value raises :class:`ConfigError` naming the table, the key and the valid choices. The trial order (balanced Latin
squares) is in :mod:`app.tools.study.schedule`.
"""

from __future__ import annotations

import itertools
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from app.core.errors import ConfigError
from app.tools.study.entities import (
    ORDERS,
    PROFILE_KEYS,
    Condition,
    Factor,
    Interface,
    Participant,
    Round,
    Task,
    check_flags,
    check_keys,
    check_number,
)


@dataclass(frozen=True)
class StudyPlan:
    """A whole study (see the module docstring); ``path`` is the TOML it came from."""

    name: str
    interfaces: tuple[Interface, ...]
    tasks: tuple[Task, ...]
    participants: tuple[Participant, ...]
    rounds: tuple[Round, ...]
    factors: tuple[Factor, ...] = ()
    flags: tuple[str, ...] = ()
    seed: int = 0
    duration_s: float = 600.0
    repetitions: int = 1
    practice: int = 0
    order: str = "conditions"
    output: Path = Path("study")
    path: Path | None = None

    def __post_init__(self) -> None:
        for kind, items in (("interface", self.interfaces), ("task", self.tasks), ("participant", self.participants),
                            ("round", self.rounds), ("factor", self.factors)):
            names = [getattr(i, "id", None) or i.name for i in items]
            dup = sorted({n for n in names if names.count(n) > 1})
            if dup:
                raise ConfigError(f"{kind} names must be unique; repeated: {', '.join(dup)}")
        if not self.interfaces or not self.tasks or not self.participants:
            raise ConfigError("a study plan needs at least one [[interfaces]], [[tasks]] and [[participants]] table")
        for rnd in self.rounds:
            titles = [self.interface(rnd, i.name).title for i in self.interfaces]
            if len(set(titles)) < len(titles):
                raise ConfigError(f"round {rnd.name}: interface labels must differ (participants choose by label); "
                                  f"got {', '.join(titles)}")
        if self.order not in ORDERS:
            raise ConfigError(f"study.order {self.order!r}: choose one of: {', '.join(ORDERS)}")
        if not (self.duration_s > 0 and self.repetitions >= 1 and self.practice >= 0):
            raise ConfigError("study: need duration_s > 0 [s], repetitions >= 1 and practice >= 0")
        ids = [p.id for p in self.participants]
        for r in self.rounds:
            missing = [p for p in r.participants if p not in ids]
            if missing:
                raise ConfigError(f"round {r.name}: unknown participant(s) {', '.join(missing)}; "
                                  f"choose from: {', '.join(ids)}")
            extra = sorted(set(r.interfaces) - {i.name for i in self.interfaces})
            if extra:
                raise ConfigError(f"round {r.name}: overrides unknown interface(s) {', '.join(extra)}; "
                                  f"choose from: {', '.join(i.name for i in self.interfaces)}")

    def conditions(self) -> list[Condition]:
        """Every interface x task x factor level, interfaces outermost."""
        levels = [[(f.name, lv) for lv, _ in f.levels] for f in self.factors]
        return [Condition(i.name, t.name, tuple(combo)) for i in self.interfaces for t in self.tasks
                for combo in itertools.product(*levels)]

    def round(self, name: str) -> Round:
        for r in self.rounds:
            if r.name == name:
                return r
        raise ConfigError(f"unknown round {name!r}; choose one of: {', '.join(r.name for r in self.rounds)}")

    def participant(self, pid: str) -> Participant:
        for p in self.participants:
            if p.id == pid:
                return p
        raise ConfigError(f"unknown participant {pid!r}; choose one of: {', '.join(p.id for p in self.participants)}")

    def round_participants(self, rnd: Round) -> list[str]:
        return list(rnd.participants) or [p.id for p in self.participants]

    def interface(self, rnd: Round, name: str) -> Interface:
        """The interface ``name`` as used in round ``rnd`` (its override, if any)."""
        return rnd.interfaces.get(name) or next(i for i in self.interfaces if i.name == name)

    def task(self, name: str) -> Task:
        return next(t for t in self.tasks if t.name == name)

    def factor_flags(self, cond: Condition) -> tuple[str, ...]:
        table = {f.name: dict(f.levels) for f in self.factors}
        return tuple(flag for f, lv in cond.levels for flag in table[f][lv])


STUDY_KEYS = ("name", "seed", "output", "duration_s", "repetitions", "practice", "order", "flags")
INTERFACE_KEYS = ("name", "driver", "label", "flags", "virtual")
TASK_KEYS = ("name", "world", "label", "flags", "duration_s")
ROUND_KEYS = ("name", "label", "participants", "interfaces")


def _interface(where: str, t: dict[str, Any], base: Interface | None = None) -> Interface:
    check_keys(where, t, INTERFACE_KEYS)
    virtual = t.get("virtual", base.virtual if base else {})
    if not isinstance(virtual, dict) or not all(isinstance(v, int | float) for v in virtual.values()):
        raise ConfigError(f"{where}: virtual must be a table of numbers (see docs/study.md), got {virtual!r}")
    return Interface(name=t.get("name", base.name if base else ""), driver=t.get("driver", base.driver if base else ""),
                     label=t.get("label", base.label if base else ""),
                     flags=check_flags(where, t.get("flags", list(base.flags) if base else [])),
                     virtual={k: float(v) for k, v in virtual.items()})


def _participant(t: dict[str, Any]) -> Participant:
    if "id" not in t:
        raise ConfigError(f"[[participants]] entry {t!r} has no id; give each participant an id such as \"P1\"")
    quals = t.get("machinery_qualifications", [])
    quals = [quals] if isinstance(quals, str) else quals
    if not isinstance(quals, list):
        raise ConfigError(f"participant {t['id']}: machinery_qualifications must be a list of strings")
    return Participant(id=t["id"], trade=t.get("trade", ""), machinery_qualifications=tuple(quals),
                       computer_literacy=t.get("computer_literacy", ""),
                       extra={k: v for k, v in t.items() if k not in PROFILE_KEYS})


def plan_from_dict(data: dict[str, Any], path: Path | None = None) -> StudyPlan:
    """Build and validate a :class:`StudyPlan` from parsed TOML."""
    check_keys("plan", data, ("study", "interfaces", "tasks", "factors", "rounds", "participants"))
    study = data.get("study", {})
    check_keys("[study]", study, STUDY_KEYS)
    interfaces = tuple(_interface(f"[[interfaces]] {t.get('name', '?')}", t) for t in data.get("interfaces", []))
    by_name = {i.name: i for i in interfaces}
    tasks = []
    for t in data.get("tasks", []):
        check_keys(f"[[tasks]] {t.get('name', '?')}", t, TASK_KEYS)
        tasks.append(Task(name=t.get("name", ""), world=t.get("world", ""), label=t.get("label", ""),
                          flags=check_flags(f"task {t.get('name')}", t.get("flags", [])),
                          duration_s=None if t.get("duration_s") is None else
                          check_number(f"task {t.get('name')} duration_s", t["duration_s"])))
    factors = []
    for f in data.get("factors", []):
        check_keys(f"[[factors]] {f.get('name', '?')}", f, ("name", "levels"))
        levels = f.get("levels", {})
        if not isinstance(levels, dict):
            raise ConfigError(f"factor {f.get('name')}: levels must be a table of level name -> flags list")
        factors.append(Factor(f.get("name", ""), tuple((k, check_flags(f"factor {f.get('name')} level {k}", v))
                                                       for k, v in levels.items())))
    rounds = []
    for r in data.get("rounds", [{"name": "main"}]):
        check_keys(f"[[rounds]] {r.get('name', '?')}", r, ROUND_KEYS)
        overrides = {}
        for name, t in r.get("interfaces", {}).items():
            if name not in by_name:
                raise ConfigError(f"round {r.get('name')}: overrides unknown interface {name!r}; choose from: "
                                  f"{', '.join(by_name)}")
            overrides[name] = _interface(f"round {r.get('name')} interface {name}", {**t, "name": name}, by_name[name])
        rounds.append(Round(name=r.get("name", ""), label=r.get("label", ""),
                            participants=tuple(r.get("participants", [])), interfaces=overrides))
    output = Path(study.get("output", "study"))
    return StudyPlan(name=study.get("name", path.stem if path else "study"), interfaces=interfaces,
                     tasks=tuple(tasks), participants=tuple(_participant(p) for p in data.get("participants", [])),
                     rounds=tuple(rounds), factors=tuple(factors), flags=check_flags("[study]", study.get("flags", [])),
                     seed=check_number("study.seed", study.get("seed", 0), int),
                     duration_s=check_number("study.duration_s", study.get("duration_s", 600.0)),
                     repetitions=check_number("study.repetitions", study.get("repetitions", 1), int),
                     practice=check_number("study.practice", study.get("practice", 0), int),
                     order=study.get("order", "conditions"), output=output, path=path)


def load_plan(path: Path) -> StudyPlan:
    """Read and validate the study plan at ``path``."""
    if not path.is_file():
        raise ConfigError(f"study plan {path} does not exist; see docs/examples/dissertation-study.toml")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path} is not valid TOML ({exc}); fix the line it names") from None
    return plan_from_dict(data, path)

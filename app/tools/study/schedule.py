"""Counterbalanced trial order: balanced Latin squares (Williams designs) and each participant's trial list.

:func:`balanced_latin_square` gives, for n conditions, a square in which every condition takes every position
once and, for even n, every condition immediately follows every other exactly once (first-order carry-over
balanced). For odd n no single square can balance carry-over, so the standard construction appends the mirror
image of the square: 2n rows in two blocks, each block a Latin square, and every ordered pair adjacent exactly
twice. Participant k (in the round's order) takes row k mod rows; a study is fully balanced when the number of
participants is a multiple of the number of rows.

With ``order = "interface_blocks"`` the square is over interfaces and, inside each interface's block, over the
interface's cells (task x factor levels), the inner row advancing with the block so the cells rotate too.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from app.core.errors import ConfigError
from app.tools.study.entities import Condition, Round
from app.tools.study.plan import StudyPlan


def balanced_latin_square(n: int) -> list[list[int]]:
    """Rows of condition indices 0..n-1 (n rows for even n, 2n for odd n; see the module docstring)."""
    if n < 1:
        return []
    first, low, high = [0], 1, n - 1
    for j in range(1, n):  # 0, 1, n-1, 2, n-2, ...
        if j % 2:
            first.append(low)
            low += 1
        else:
            first.append(high)
            high -= 1
    rows = [[(c + r) % n for c in first] for r in range(n)]
    return rows + [row[::-1] for row in rows] if n % 2 else rows


@dataclass(frozen=True)
class Trial:
    """One session of a participant's round: index (1-based), practice or measured, its condition and seed."""

    index: int
    condition: Condition
    practice: bool = False
    repetition: int = 0
    seed: int = 0

    @property
    def stem(self) -> str:
        """File stem of everything this trial writes: ``NN-interface+task[+factor=level]`` (+ ``-practice``)."""
        return f"{self.index:02d}-{self.condition.id}" + ("-practice" if self.practice else "")

    def to_json(self) -> dict[str, Any]:
        c = self.condition
        return {"index": self.index, "stem": self.stem, "practice": self.practice, "repetition": self.repetition,
                "seed": self.seed, "condition": c.id, "interface": c.interface, "task": c.task,
                "levels": dict(c.levels)}


def condition_order(plan: StudyPlan, row: int) -> list[Condition]:
    """The conditions in the order of square row ``row`` (wrapped) under ``plan.order``."""
    conds = plan.conditions()
    if plan.order == "conditions":
        square = balanced_latin_square(len(conds))
        return [conds[i] for i in square[row % len(square)]]
    names = [i.name for i in plan.interfaces]
    cells = sorted({c.within for c in conds}, key=[c.within for c in conds].index)
    outer, inner = balanced_latin_square(len(names)), balanced_latin_square(len(cells))
    by_key = {(c.interface, c.within): c for c in conds}
    return [by_key[(names[i], cells[j])] for block, i in enumerate(outer[row % len(outer)])
            for j in inner[(row + block) % len(inner)]]


def square_rows(plan: StudyPlan) -> int:
    """How many participants one full counterbalancing cycle takes."""
    if plan.order == "conditions":
        return len(balanced_latin_square(len(plan.conditions())))
    return len(balanced_latin_square(len(plan.interfaces)))


def schedule(plan: StudyPlan, rnd: Round, pid: str) -> list[Trial]:
    """Participant ``pid``'s trials in round ``rnd``: practice trials (``plan.practice`` per interface, before
    its first measured trial, on that trial's task) and ``plan.repetitions`` passes through the square row."""
    order = plan.round_participants(rnd)
    if pid not in order:
        plan.participant(pid)  # an unknown id lists the plan's participants
        raise ConfigError(f"participant {pid} is not in round {rnd.name} (its participants: {', '.join(order)}); "
                          "pass another --round")
    k = order.index(pid)
    seed0 = plan.seed + 100_000 * [r.name for r in plan.rounds].index(rnd.name) + 1000 * k
    trials: list[Trial] = []
    practised: set[str] = set()
    for rep in range(plan.repetitions):
        for cond in condition_order(plan, k):
            if cond.interface not in practised:
                practised.add(cond.interface)
                for _ in range(plan.practice):
                    trials.append(Trial(len(trials) + 1, cond, True, 0, seed0 + len(trials) + 1))
            trials.append(Trial(len(trials) + 1, cond, False, rep, seed0 + len(trials) + 1))
    return trials


def design(plan: StudyPlan) -> dict[str, Any]:
    """The whole counterbalancing, JSON-ready: written to ``OUT/design.json`` so every order is auditable."""
    conds = plan.conditions()
    units = [c.id for c in conds] if plan.order == "conditions" else [i.name for i in plan.interfaces]
    rounds = {}
    for rnd in plan.rounds:
        pids = plan.round_participants(rnd)
        rows = square_rows(plan)
        rounds[rnd.name] = {
            "label": rnd.title, "order": plan.order, "rows": rows,
            "square": [[units[i] for i in row] for row in balanced_latin_square(len(units))],
            "balanced": len(pids) % rows == 0,
            "participants": {pid: {"row": i % rows, "trials": [t.to_json() for t in schedule(plan, rnd, pid)]}
                             for i, pid in enumerate(pids)}}
    return {"study": plan.name, "conditions": [c.id for c in conds], "repetitions": plan.repetitions,
            "practice": plan.practice, "rounds": rounds}

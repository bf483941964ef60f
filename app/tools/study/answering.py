"""Who answers the questionnaires and where: a :class:`Form` (terminal or pygame window) or a virtual participant.

A :class:`Form` shows one question and returns the raw text typed; :func:`ask` re-asks until
:meth:`Question.parse` accepts it, showing the error each time. :class:`TerminalForm` uses ``input()``; the
pygame form is in :mod:`app.tools.study.form`. An :class:`Answerer` is what the runner talks to between trials.
"""

from __future__ import annotations

import abc
from collections.abc import Callable
from typing import Any

from app.tools.study.questionnaires import (
    COMMENTS,
    PREFERENCE_KEYS,
    SUS,
    TLX,
    AnswerError,
    Question,
    overall_questions,
    sus_score,
)


class Form(abc.ABC):
    """Where questions are shown and answers typed."""

    @abc.abstractmethod
    def show(self, title: str, lines: list[str]) -> None:
        """Show a heading and information (no answer expected)."""

    @abc.abstractmethod
    def read(self, question: Question, error: str | None) -> str:
        """Show ``question`` (with the previous ``error``, if any) and return the raw text typed.
        Ctrl-C or closing the window raises KeyboardInterrupt (the study stops and resumes later)."""

    @abc.abstractmethod
    def confirm(self, text: str) -> None:
        """Wait until the researcher presses Enter."""

    @abc.abstractmethod
    def close(self) -> None:
        """Release the window, if any."""


def ask(form: Form, question: Question) -> int | str:
    """Ask until the answer parses; each bad answer is shown its error and the question again."""
    error = None
    while True:
        try:
            return question.parse(form.read(question, error))
        except AnswerError as exc:
            error = str(exc)


def ask_all(form: Form, title: str, questions: tuple[Question, ...]) -> dict[str, Any]:
    form.show(title, [])
    return {q.key: ask(form, q) for q in questions}


class TerminalForm(Form):
    """The plain terminal: ``input()`` and ``print()`` (replaceable for another console)."""

    def __init__(self, read_line: Callable[[str], str] = input, write: Callable[[str], None] = print) -> None:
        self.read_line, self.write = read_line, write

    def show(self, title: str, lines: list[str]) -> None:
        self.write(f"\n== {title} ==")
        for line in lines:
            self.write(line)

    def read(self, question: Question, error: str | None) -> str:
        if error:
            self.write(f"  ! {error}")
        if question.kind == "choice":
            self.write(f"{question.text}\n" + "\n".join(f"  {i}) {c}" for i, c in enumerate(question.choices, 1)))
            return self.read_line("> ")
        return self.read_line(f"{question.text} [{question.hint()}]\n> ")

    def confirm(self, text: str) -> None:
        self.read_line(f"{text} [Enter] ")

    def close(self) -> None:
        self.write("")  # end the last prompt's line


class Answerer(abc.ABC):
    """Who answers between trials: a person at a :class:`Form`, or a virtual participant."""

    @abc.abstractmethod
    def ready(self, text: str) -> None:
        """Before a trial: wait until it may start."""

    @abc.abstractmethod
    def trial(self, title: str, metrics: dict[str, Any], task: str) -> dict[str, Any]:
        """After a measured trial: ``{"tlx": {scale: 0..100}, "positives": str, "negatives": str}``."""

    @abc.abstractmethod
    def final(self, interfaces: dict[str, str], mean_tlx: dict[str, float]) -> dict[str, Any]:
        """After the round: ``{"overall": {key: answer}, "sus": {interface: {"items": [...], "score": x}}}``;
        ``interfaces`` maps name -> label, choices are answered with names."""


class FormAnswerer(Answerer):
    """A person answering at a :class:`Form` (terminal or pygame)."""

    def __init__(self, form: Form) -> None:
        self.form = form

    def ready(self, text: str) -> None:
        self.form.confirm(text)
        self.form.close()  # the session's own windows take over until the questions

    def trial(self, title: str, metrics: dict[str, Any], task: str) -> dict[str, Any]:
        tlx = ask_all(self.form, f"{title}: NASA-TLX (0-100)", TLX)
        comments = ask_all(self.form, f"{title}: comments on the interface", COMMENTS)
        return {"tlx": tlx, **comments}

    def final(self, interfaces: dict[str, str], mean_tlx: dict[str, float]) -> dict[str, Any]:
        names = {label: name for name, label in interfaces.items()}
        overall = ask_all(self.form, "Overall questions", overall_questions(tuple(names)))
        overall = {k: names.get(v, v) if k in PREFERENCE_KEYS else v for k, v in overall.items()}
        sus = {}
        for name, label in interfaces.items():
            items = ask_all(self.form, f"System Usability Scale: {label} (1 = strongly disagree, 5 = strongly agree)",
                            SUS)
            values = [int(items[q.key]) for q in SUS]
            sus[name] = {"items": values, "score": sus_score(values)}
        return {"overall": overall, "sus": sus}

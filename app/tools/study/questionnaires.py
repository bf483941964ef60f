"""The instruments: raw NASA-TLX, the dissertation's per-interface comments and five overall questions, SUS.

* Raw NASA-TLX (Hart and Staveland 1988; "raw" = unweighted, Hart 2006): six 0-100 scales after every measured
  trial; the overall workload is their mean. Performance runs from 0 = perfect to 100 = failure.
* Comments after every measured trial, as the dissertation recorded them per interface (section 4.7.3,
  "Comments Regarding the Interfaces"): positives and negatives, free text (may be empty).
* At the end of a round: the dissertation's five "Overall Questions" (section 4.7.3, in its words) and the System
  Usability Scale (Brooke 1996) for each interface used: ten 1-5 items, scored 0-100.

Who answers, and where (terminal, pygame window, virtual participant), is in :mod:`app.tools.study.answering`.
"""

from __future__ import annotations

from dataclasses import dataclass

from app.core.errors import ConfigError, HmmError


class AnswerError(HmmError):
    """An answer that does not fit its question; the message says what to type."""


@dataclass(frozen=True)
class Question:
    """One item. ``kind``: "scale" (integer low..high), "choice" (one of ``choices``) or "text"."""

    key: str
    text: str
    kind: str = "text"
    low: int = 0
    high: int = 100
    anchors: tuple[str, str] = ("", "")
    choices: tuple[str, ...] = ()
    required: bool = False

    def __post_init__(self) -> None:
        if self.kind not in ("scale", "choice", "text"):
            raise ConfigError(f"question {self.key}: kind must be scale, choice or text, got {self.kind!r}")

    def hint(self) -> str:
        """What to type, shown with the question and in the error after a bad answer."""
        if self.kind == "scale":
            return f"a whole number {self.low} ({self.anchors[0]}) to {self.high} ({self.anchors[1]})"
        if self.kind == "choice":
            return "the number or name of one of: " + ", ".join(f"{i}) {c}" for i, c in enumerate(self.choices, 1))
        return "some text" if self.required else "some text, or Enter for none"

    def parse(self, raw: str) -> int | str:
        """The answer ``raw`` means, or :class:`AnswerError` saying what to type instead."""
        text = raw.strip()
        if self.kind == "scale":
            try:
                value = int(text)
            except ValueError:
                raise AnswerError(f"{text!r} is not a whole number; type {self.hint()}") from None
            if not self.low <= value <= self.high:
                raise AnswerError(f"{value} is outside {self.low}..{self.high}; type {self.hint()}")
            return value
        if self.kind == "choice":
            if text.isdigit() and 1 <= int(text) <= len(self.choices):
                return self.choices[int(text) - 1]
            for c in self.choices:
                if text.casefold() == c.casefold():
                    return c
            raise AnswerError(f"{text!r} is not one of the choices; type {self.hint()}")
        if self.required and not text:
            raise AnswerError("an answer is needed here; type a few words")
        return text


TLX_SCALES: tuple[tuple[str, str, str, tuple[str, str]], ...] = (  # key, title, NASA's question, anchors
    ("mental", "Mental Demand", "How mentally demanding was the task?", ("Very Low", "Very High")),
    ("physical", "Physical Demand", "How physically demanding was the task?", ("Very Low", "Very High")),
    ("temporal", "Temporal Demand", "How hurried or rushed was the pace of the task?", ("Very Low", "Very High")),
    ("performance", "Performance",
     "How successful were you in accomplishing what you were asked to do?", ("Perfect", "Failure")),
    ("effort", "Effort",
     "How hard did you have to work to accomplish your level of performance?", ("Very Low", "Very High")),
    ("frustration", "Frustration",
     "How insecure, discouraged, irritated, stressed, and annoyed were you?", ("Very Low", "Very High")),
)
TLX_KEYS = tuple(k for k, *_ in TLX_SCALES)
TLX = tuple(Question(k, f"{title}: {text}", "scale", 0, 100, anchors) for k, title, text, anchors in TLX_SCALES)
COMMENTS = (Question("positives", "Positives: what worked well with this interface?"),
            Question("negatives", "Negatives: what did not work, or would you change?"))

SUS_ITEMS = (  # Brooke (1996), the standard wording; odd items are positive, even items negative
    "I think that I would like to use this system frequently.",
    "I found the system unnecessarily complex.",
    "I thought the system was easy to use.",
    "I think that I would need the support of a technical person to be able to use this system.",
    "I found the various functions in this system were well integrated.",
    "I thought there was too much inconsistency in this system.",
    "I would imagine that most people would learn to use this system very quickly.",
    "I found the system very cumbersome to use.",
    "I felt very confident using the system.",
    "I needed to learn a lot of things before I could get going with this system.",
)
SUS = tuple(Question(str(i), text, "scale", 1, 5, ("Strongly disagree", "Strongly agree"))
            for i, text in enumerate(SUS_ITEMS, 1))

OVERALL_TEXT = (  # the dissertation's wording, section 4.7.3 "Overall Questions"
    ("simplest", "Which Interface was simplest to understand?"),
    ("most_accurate", "Which interface gave you more accurate control?"),
    ("preferred", "Which interface do you prefer and why?"),
    ("least_preferred", "Which interface do you least prefer."),
    ("features", "If you had two features you would change on the preferred interface what would they be?"),
)
PREFERENCE_KEYS = ("simplest", "most_accurate", "preferred", "least_preferred")


def overall_questions(interfaces: tuple[str, ...]) -> tuple[Question, ...]:
    """The five overall questions for these interface labels: a choice and a reason for each of the first
    four ("why" is required for the preferred one, as asked), two features for the fifth."""
    out: list[Question] = []
    for key, text in OVERALL_TEXT[:4]:
        out.append(Question(key, text, "choice", choices=interfaces))
        out.append(Question(f"{key}_why", "Why? (" + text.rstrip("?.").lower() + ")", required=key == "preferred"))
    out += [Question("feature_1", OVERALL_TEXT[4][1] + " First feature:", required=True),
            Question("feature_2", OVERALL_TEXT[4][1] + " Second feature:", required=True)]
    return tuple(out)


def tlx_overall(tlx: dict[str, int]) -> float:
    """Raw TLX workload: the unweighted mean of the six scales (0-100)."""
    return sum(tlx[k] for k in TLX_KEYS) / len(TLX_KEYS)


def sus_score(items: list[int]) -> float:
    """SUS 0-100 from the ten 1-5 responses: 2.5 x (sum of (x - 1) over odd items + (5 - x) over even items)."""
    if len(items) != 10 or not all(1 <= x <= 5 for x in items):
        raise AnswerError(f"SUS needs ten responses 1..5, got {items!r}")
    return 2.5 * sum((x - 1) if i % 2 == 0 else (5 - x) for i, x in enumerate(items))

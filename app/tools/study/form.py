"""The questionnaire in a pygame window (the operator console's look), for a participant at the simulator.

One question at a time. Type the answer and press Enter. On a 0-100 or 1-5 scale, Left/Right also move the
marker (by 5 on TLX scales, by 1 on SUS items). On a choice, the number keys pick an option. A bad answer is
shown in red and the question stays. Closing the window counts as Ctrl-C: the study stops and resumes later.
The window closes while a session runs (the session has its own console) and reopens for the questions.
"""

from __future__ import annotations

import os

from app.core.errors import DisplayError
from app.tools.study.answering import Form
from app.tools.study.questionnaires import Question

BG, FG, DIM, WARN, ACCENT = (22, 24, 30), (230, 230, 230), (120, 125, 135), (230, 60, 50), (80, 160, 255)
SIZE = (900, 420)  # [px]


def has_display() -> bool:
    """True when a window can be shown to a person (X11 or Wayland)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _wrap(text: str, width: int = 88) -> list[str]:
    lines, line = [], ""
    for word in text.split():
        if line and len(line) + 1 + len(word) > width:
            lines.append(line)
            line = word
        else:
            line = f"{line} {word}".strip()
    return [*lines, line] if line else lines


class PygameForm(Form):
    """The questionnaire window (see the module docstring)."""

    def __init__(self) -> None:
        if not has_display() and os.environ.get("SDL_VIDEODRIVER") != "dummy":
            raise DisplayError("the pygame questionnaire needs a display; use --form terminal")
        import pygame

        self.pg = pygame
        self.screen = None
        self.title = ""
        self._open()

    def _open(self) -> None:
        """Open the window (again, after :meth:`close` hid it while a session ran)."""
        pg = self.pg
        pg.display.init()
        pg.font.init()
        self.screen = pg.display.set_mode(SIZE)
        pg.display.set_caption("hmm teleop: study questionnaire")
        self.font = pg.font.Font(None, 26)

    def _draw(self, lines: list[tuple[str, tuple[int, int, int]]], bar: tuple[int, int, int] | None = None) -> None:
        if self.screen is None:
            self._open()
        self.screen.fill(BG)
        self.screen.blit(self.font.render(self.title, True, ACCENT), (20, 16))
        y = 56
        for text, colour in lines:
            self.screen.blit(self.font.render(text, True, colour), (20, y))
            y += 28
        if bar is not None:  # (low, high, value) marker on a scale
            low, high, value = bar
            self.pg.draw.rect(self.screen, DIM, (20, y + 10, 600, 12), 1)
            x = 20 + int(600 * (value - low) / (high - low))
            self.pg.draw.rect(self.screen, ACCENT, (x - 3, y + 4, 6, 24))
        self.pg.display.flip()

    def _key(self):
        """The next key press (blocking); closing the window raises KeyboardInterrupt."""
        pg = self.pg
        while True:
            event = pg.event.wait()
            if event.type == pg.QUIT:
                raise KeyboardInterrupt("questionnaire window closed")
            if event.type == pg.KEYDOWN:
                return event

    def show(self, title: str, lines: list[str]) -> None:
        self.title = title
        self._draw([(line, FG) for line in lines])

    def read(self, question: Question, error: str | None) -> str:
        pg, typed = self.pg, ""
        value = None if question.kind != "scale" else (question.low + question.high) // 2
        step = 5 if question.high - question.low >= 20 else 1
        while True:
            lines = [(t, FG) for t in _wrap(question.text)]
            if question.kind == "choice":
                lines += [(f"  {i}) {c}", FG) for i, c in enumerate(question.choices, 1)]
            shown = typed if typed or value is None else str(value)
            lines += [(f"> {shown}_", ACCENT), (question.hint(), DIM)]
            if error:
                lines += [(t, WARN) for t in _wrap(error)]
            bar = (question.low, question.high, value) if value is not None else None
            self._draw(lines, bar)
            event = self._key()
            if event.key in (pg.K_RETURN, pg.K_KP_ENTER):
                return typed or (str(value) if value is not None else "")
            if event.key == pg.K_BACKSPACE:
                typed = typed[:-1]
            elif event.key in (pg.K_LEFT, pg.K_RIGHT) and value is not None:
                value = min(question.high, max(question.low, value + (step if event.key == pg.K_RIGHT else -step)))
                typed = ""
            elif event.key == pg.K_ESCAPE:
                typed = ""
            elif event.unicode and event.unicode.isprintable():
                typed += event.unicode
                if value is not None and typed.isdigit():
                    value = min(question.high, max(question.low, int(typed)))

    def confirm(self, text: str) -> None:
        self._draw([(t, FG) for t in _wrap(text)] + [("press Enter", DIM)])
        while self._key().key not in (self.pg.K_RETURN, self.pg.K_KP_ENTER):
            pass

    def close(self) -> None:
        """Close the window; the next question opens it again."""
        if self.screen is not None:
            self.pg.display.quit()
            self.screen = None

"""The instruments: scoring (raw TLX, SUS), the terminal questionnaire re-asking bad answers, the pygame form
driven by key events (SDL dummy video driver)."""

from __future__ import annotations

import io

import pytest

from app.tools.study.answering import FormAnswerer, TerminalForm
from app.tools.study.questionnaires import (
    OVERALL_TEXT,
    SUS,
    TLX,
    TLX_KEYS,
    AnswerError,
    Question,
    sus_score,
    tlx_overall,
)


def test_sus_and_raw_tlx_scores() -> None:
    assert sus_score([5, 1] * 5) == 100.0
    assert sus_score([1, 5] * 5) == 0.0
    assert sus_score([3] * 10) == 50.0
    assert sus_score([4, 2, 5, 1, 4, 2, 3, 3, 4, 2]) == 2.5 * (3 + 3 + 4 + 4 + 3 + 3 + 2 + 2 + 3 + 3)
    with pytest.raises(AnswerError, match=r"ten responses 1\.\.5"):
        sus_score([3] * 9)
    assert tlx_overall(dict(zip(TLX_KEYS, (10, 20, 30, 40, 50, 60), strict=True))) == 35.0
    assert [q.anchors for q in TLX][3] == ("Perfect", "Failure")
    assert len(SUS) == 10 and SUS[0].text == "I think that I would like to use this system frequently."


def test_the_dissertations_overall_questions_in_its_words() -> None:
    assert [t for _, t in OVERALL_TEXT] == [
        "Which Interface was simplest to understand?", "Which interface gave you more accurate control?",
        "Which interface do you prefer and why?", "Which interface do you least prefer.",
        "If you had two features you would change on the preferred interface what would they be?"]


def test_question_parsing_says_what_to_type() -> None:
    scale = TLX[0]
    assert scale.parse(" 65 ") == 65
    with pytest.raises(AnswerError, match=r"outside 0..100; type a whole number 0 \(Very Low\) to 100"):
        scale.parse("101")
    choice = Question("q", "Which?", "choice", choices=("Master Arm", "Joystick"))
    assert choice.parse("2") == "Joystick" and choice.parse("master arm") == "Master Arm"
    with pytest.raises(AnswerError, match=r"1\) Master Arm, 2\) Joystick"):
        choice.parse("3")


def _terminal(monkeypatch, lines: list[str]) -> TerminalForm:
    monkeypatch.setattr("sys.stdin", io.StringIO("\n".join(lines) + "\n"))
    return TerminalForm()


def test_terminal_questionnaire_reasks_until_each_answer_is_valid(monkeypatch, capsys) -> None:
    lines = ["seventy", "150", "70", "20", "-5", "35", "50", "10", "60", "5", "Read the signal", ""]
    answers = FormAnswerer(_terminal(monkeypatch, lines)).trial("Trial 1", {}, "Pin place")
    assert answers == {"tlx": {"mental": 70, "physical": 20, "temporal": 35, "performance": 50, "effort": 10,
                               "frustration": 60}, "positives": "5", "negatives": "Read the signal"}
    out = capsys.readouterr().out
    assert "'seventy' is not a whole number" in out and "150 is outside 0..100" in out and "-5 is outside" in out
    assert out.count("How mentally demanding was the task?") == 3  # asked again after each bad answer


def test_terminal_final_questions_map_labels_to_interface_names(monkeypatch, capsys) -> None:
    ifaces = {"master_arm": "Master Arm", "joystick": "Joystick Interface"}
    lines = ["1", "one hand does it", "joystick interface", "", "3", "1", "", "because it does what you want",
             "2", "", "", "grip", "speed control", *(["4", "2"] * 5), *(["2", "4"] * 5)]
    final = FormAnswerer(_terminal(monkeypatch, lines)).final(ifaces, {})
    o = final["overall"]
    assert (o["simplest"], o["most_accurate"], o["preferred"], o["least_preferred"]) == (
        "master_arm", "joystick", "master_arm", "joystick")
    assert o["simplest_why"] == "one hand does it" and o["preferred_why"] == "because it does what you want"
    assert (o["feature_1"], o["feature_2"]) == ("grip", "speed control")
    assert final["sus"] == {"master_arm": {"items": [4, 2] * 5, "score": 75.0},
                            "joystick": {"items": [2, 4] * 5, "score": 25.0}}
    out = capsys.readouterr().out
    assert "'3' is not one of the choices" in out and "an answer is needed here" in out


def test_end_of_input_stops_the_questionnaire(monkeypatch) -> None:
    with pytest.raises(EOFError):
        FormAnswerer(_terminal(monkeypatch, ["50"])).trial("Trial 1", {}, "Pin place")


def _keys(pg, *keys: object) -> None:
    for k in keys:
        if isinstance(k, str):
            pg.event.post(pg.event.Event(pg.KEYDOWN, key=ord(k), unicode=k, mod=0, scancode=0))
        else:
            pg.event.post(pg.event.Event(pg.KEYDOWN, key=k, unicode="", mod=0, scancode=0))


def test_pygame_form_types_steps_and_reasks(monkeypatch) -> None:
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    from app.tools.study.answering import ask
    from app.tools.study.form import PygameForm

    form = PygameForm()
    pg = form.pg
    try:
        _keys(pg, "1", "5", "0", pg.K_RETURN, pg.K_BACKSPACE, pg.K_BACKSPACE, pg.K_BACKSPACE,
              pg.K_RIGHT, pg.K_RIGHT, pg.K_RETURN)
        assert ask(form, TLX[0]) == 60  # 150 refused; then the marker from 50 moved two steps of 5
        _keys(pg, "2", pg.K_RETURN)
        assert ask(form, Question("q", "Which?", "choice", choices=("Master Arm", "Joystick"))) == "Joystick"
        pg.event.post(pg.event.Event(pg.QUIT))
        with pytest.raises(KeyboardInterrupt):
            ask(form, TLX[1])
    finally:
        form.close()

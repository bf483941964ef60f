"""``study run`` with a person at the terminal (answers typed on stdin), and Ctrl-C in the middle of a session:
the study pauses with exit code 130, and the same command resumes by setting the interrupted trial aside."""

from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from app.core.errors import ConfigError
from app.tools.study.main import main

ROOT = Path(__file__).resolve().parent.parent
ONE = ('[study]\nseed = 1\nflags = ["--headless", "--actuators", "ideal", "--no-progress"]\n'
       '[[interfaces]]\nname = "auto"\nlabel = "Autopilot"\ndriver = "scripted"\n'
       '[[tasks]]\nname = "pin"\nworld = "pin_place"\nduration_s = 3.0\n'
       '[[participants]]\nid = "P1"\ntrade = "Rigger Supervisor"\nmachinery_qualifications = ["20ton Crane"]\n'
       'computer_literacy = "Office suite, GSAP"\nshift = "night"\n')


def test_study_run_asks_the_person_at_the_terminal_and_keeps_everything(tmp_path, monkeypatch, capsys) -> None:
    plan, out = tmp_path / "plan.toml", tmp_path / "out"
    plan.write_text(ONE)
    answers = ["", "55", "20", "30", "15", "40", "10", "Read the signal", "Delay",  # Enter to start, TLX, comments
               "1", "one hand", "1", "", "1", "it does what you want", "1", "", "grip", "speed",  # overall
               *["4", "2"] * 5]  # SUS
    monkeypatch.setattr("sys.stdin", io.StringIO("\n".join(answers) + "\n"))
    assert main(["run", str(plan), "--participant", "P1", "--form", "terminal", "--out", str(out)]) == 0
    folder = out / "main" / "P1"
    record = json.loads((folder / "01-auto+pin.answers.json").read_text())
    assert record["answers"]["tlx"]["mental"] == 55 and record["answers"]["tlx_overall"] == pytest.approx(170 / 6)
    assert record["answers"]["positives"] == "Read the signal" and record["metrics"]["sim_time_s"] == 3.0
    assert record["argv"][:3] == [sys.executable, "main.py", "--world"] and "--headless" in record["argv"]
    assert (folder / "01-auto+pin.rrd").stat().st_size > 0 and (folder / "01-auto+pin.commands.jsonl").is_file()
    final = json.loads((folder / "final.answers.json").read_text())
    assert final["overall"]["preferred"] == "auto" and final["sus"]["auto"]["score"] == 75.0
    profile = json.loads((folder / "participant.json").read_text())
    assert profile == {"id": "P1", "trade": "Rigger Supervisor", "machinery_qualifications": ["20ton Crane"],
                       "computer_literacy": "Office suite, GSAP", "shift": "night"}
    assert "How mentally demanding was the task?" in capsys.readouterr().out
    with pytest.raises(ConfigError, match="P1 has finished every round"):
        main(["run", str(plan), "--participant", "P1", "--form", "terminal", "--out", str(out)])
    with pytest.raises(ConfigError, match="unknown participant 'P7'; choose one of: P1"):
        main(["run", str(plan), "--participant", "P7", "--out", str(out)])


def test_ctrl_c_mid_session_pauses_and_the_rerun_sets_the_trial_aside(tmp_path) -> None:
    plan = tmp_path / "one.toml"
    plan.write_text('[study]\nseed = 1\n[[interfaces]]\nname = "pad"\ndriver = "gamepad"\n'
                    'virtual = { speed_scale = 0.2 }\n'  # a slow operator: the session is still running at the signal
                    '[[tasks]]\nname = "pin"\nworld = "pin_place"\n[[participants]]\nid = "P1"\n')
    out = tmp_path / "out"
    argv = [sys.executable, "main.py", "study", "dry-run", str(plan), "--participants", "1", "--duration", "60",
            "--out", str(out)]
    env = {**os.environ, "RERUN_ANALYTICS": "0"}
    proc = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    trial = out / "main" / "V1" / "01-pad+pin"
    deadline = time.monotonic() + 60
    commands = trial.with_suffix(".commands.jsonl")
    while not (commands.is_file() and commands.stat().st_size > 20_000) and time.monotonic() < deadline:
        time.sleep(0.05)  # the command log grows every tick: the session is running
    proc.send_signal(signal.SIGINT)
    text = proc.communicate(timeout=90)[0]
    assert proc.returncode == 130 and "run the same command to resume" in text, text
    metrics = json.loads(trial.with_suffix(".metrics.json").read_text())
    assert metrics["stop_signal"] == "SIGINT" and metrics["end_reason"] == "interrupted"  # stopped cleanly
    assert not (out / "main" / "V1" / "01-pad+pin.answers.json").exists()
    assert main(["dry-run", str(plan), "--participants", "1", "--duration", "2", "--out", str(out)]) == 0
    assert (out / "main" / "V1" / "aborted" / "01-pad+pin.attempt1.log").is_file()
    record = json.loads((out / "main" / "V1" / "01-pad+pin.answers.json").read_text())
    assert record["resumed"] is False and record["metrics"]["sim_time_s"] == pytest.approx(2.0)

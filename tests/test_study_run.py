"""Operator trials end to end: a dry-run (virtual participants, real ``main.py`` sessions) writes one folder per
participant and a report with every section; a rerun resumes exactly at the unfinished trials after a crash;
nothing is overwritten. (Ctrl-C and the terminal questionnaire of ``study run``: test_study_resume.py.)"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from app.core.errors import ConfigError
from app.tools.study.main import main, virtual_plan
from app.tools.study.plan import load_plan
from app.tools.study.report import SECTIONS
from app.tools.study.runner import Launch, run_participant
from app.tools.study.virtual import VirtualAnswers

PLAN = """
[study]
name = "rehearsal"
seed = 3
duration_s = 60.0
flags = ["--record-hz", "20"]

[[interfaces]]
name = "master"
driver = "master_arm"
virtual = {{ reaction_delay_ms = 250.0 }}

[[interfaces]]
name = "pad"
driver = "gamepad"
flags = ["--mapping", "mk1"]

[[interfaces]]
name = "phone"
driver = "phone"
virtual = {{ noise_ms = 40.0, lapse = 0.05 }}

[[tasks]]
name = "pin"
world = "pin_place"
{extra}
[[participants]]
id = "P1"
trade = "Fitter"
"""
TRIAL_FILES = (".rrd", ".metrics.json", ".commands.jsonl", ".log", ".answers.json")


def _write_plan(path: Path, extra: str = "") -> Path:
    path.write_text(PLAN.format(extra=extra))
    return path


@pytest.fixture(scope="module")
def dry(tmp_path_factory) -> tuple[Path, Path]:
    tmp = tmp_path_factory.mktemp("dry")
    plan = _write_plan(tmp / "plan.toml")
    out = tmp / "out"
    assert main(["dry-run", str(plan), "--participants", "2", "--duration", "2", "--out", str(out)]) == 0
    return plan, out


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_dry_run_writes_one_folder_per_participant_and_a_full_report(dry) -> None:
    _, out = dry
    design = json.loads((out / "design.json").read_text())
    assert set(design["rounds"]["main"]["participants"]) == {"V1", "V2"}
    for k, pid in enumerate(("V1", "V2")):
        folder = out / "main" / pid
        trials = design["rounds"]["main"]["participants"][pid]["trials"]
        assert [t["condition"] for t in trials] == [
            ["master+pin", "pad+pin", "phone+pin"][i] for i in [[0, 1, 2], [1, 2, 0]][k]]  # rows of the 3-square
        assert json.loads((folder / "participant.json").read_text())["skill"]["speed_scale"] > 0
        for t in trials:
            for suffix in TRIAL_FILES:
                assert (folder / (t["stem"] + suffix)).is_file(), t["stem"] + suffix
            record = json.loads((folder / f"{t['stem']}.answers.json").read_text())
            metrics = json.loads((folder / f"{t['stem']}.metrics.json").read_text())
            assert record["metrics"]["sim_time_s"] == metrics["sim_time_s"] == pytest.approx(2.0)
            assert metrics["driver"] == "scripted" and metrics["world"] == "pin_place"
            assert 0 <= record["answers"]["tlx_overall"] <= 100 and record["argv"][1] == "main.py"
            delay = float(record["argv"][record["argv"].index("--inject-delay") + 1])
            assert metrics["injection"]["delay_s"] == pytest.approx(delay / 1e3)  # the profile reached the session
        skill = json.loads((folder / "participant.json").read_text())["skill"]
        master = json.loads((folder / f"{trials[[t['condition'] for t in trials].index('master+pin')]['stem']}"
                                       ".metrics.json").read_text())
        assert master["injection"]["delay_s"] == pytest.approx((skill["reaction_delay_ms"] + 250.0) / 1e3, abs=1e-3)
        final = json.loads((folder / "final.answers.json").read_text())
        assert set(final["sus"]) == {"master", "pad", "phone"} and final["overall"]["preferred"] in final["sus"]
    md = (out / "report" / "report.md").read_text()
    page = (out / "report" / "report.html").read_text()
    for title in SECTIONS:
        assert f"\n## {title}\n" in md and f"<h2>{title}</h2>" in page.replace("&#x27;", "'"), title
    summary = json.loads((out / "report" / "summary.json").read_text())
    assert [c["condition"] for c in summary["conditions"]] == ["master+pin", "pad+pin", "phone+pin"]
    assert all(c["trials"] == 2 for c in summary["conditions"])
    (fried,) = [t for t in summary["tests"] if t["measure"] == "tlx_overall"]
    assert fried["participants"] == ["V1", "V2"] and fried["friedman"] is not None
    assert (out / "report" / "box_time_main.png").stat().st_size > 5000


def test_resume_skips_exactly_the_finished_trials(dry, tmp_path) -> None:
    _, src = dry
    out = tmp_path / "out"
    shutil.copytree(src, out)
    folder = out / "main" / "V2"
    stems = [t["stem"] for t in json.loads((out / "design.json").read_text())["rounds"]["main"]["participants"]
             ["V2"]["trials"]]
    # a crash in trial 2's session (no metrics, a partial recording) and in trial 3's questions (session done)
    for name in (f"{stems[1]}.answers.json", f"{stems[1]}.metrics.json", f"{stems[2]}.answers.json",
                 "final.answers.json"):
        (folder / name).unlink()
    before = _snapshot(out)
    plan = _write_plan(tmp_path / "plan.toml")
    assert main(["dry-run", str(plan), "--participants", "2", "--duration", "2", "--out", str(out)]) == 0
    after = _snapshot(out)
    changed = {k for k in before if before[k] != after.get(k) and not k.startswith("report/")}  # report: derived
    again = {f"main/V2/{stems[1]}{s}" for s in (".rrd", ".commands.jsonl", ".log")}  # trial 2's session, rerun
    assert changed <= {"design.json", *again}
    assert json.loads(after["design.json"]) == json.loads(before["design.json"])
    for path in again:  # the interrupted session's files are kept, not overwritten
        stem, suffix = path.split("/")[-1].split(".", 1)
        assert after[f"main/V2/aborted/{stem}.attempt1.{suffix}"] == before[path]
    new = set(after) - set(before)
    assert {f"main/V2/{stems[1]}{s}" for s in (".metrics.json", ".answers.json")} | {
        f"main/V2/{stems[2]}.answers.json", "main/V2/final.answers.json"} <= new
    assert not any(k.startswith(("main/V1/", f"main/V2/{stems[0]}")) for k in new | changed)
    rerun = json.loads((folder / f"{stems[1]}.answers.json").read_text())
    asked = json.loads((folder / f"{stems[2]}.answers.json").read_text())
    assert rerun["resumed"] is False and rerun["returncode"] == 0  # its session ran again
    assert asked["resumed"] is True and asked["argv"] is None  # only its questions were asked again
    assert before[f"main/V2/{stems[2]}.metrics.json"] == after[f"main/V2/{stems[2]}.metrics.json"]


def test_finished_rounds_and_changed_plans_are_refused(dry, tmp_path) -> None:
    plan_path, out = dry
    vplan, skills = virtual_plan(load_plan(plan_path), 2, 3)
    with pytest.raises(ConfigError, match=r"V1 has finished round main .* pass another --round or --participant"):
        run_participant(vplan, vplan.rounds[0], "V1", out, Launch(skill=skills["V1"]), VirtualAnswers("V1", 3), {})
    changed = _write_plan(tmp_path / "changed.toml", '\n[[tasks]]\nname = "chain"\nworld = "hoist_chain"\n')
    before = _snapshot(out)
    with pytest.raises(ConfigError, match=r"no longer has the conditions of .*design\.json; restore the plan or "
                                          r"pass --out NEW_FOLDER"):
        main(["dry-run", str(changed), "--participants", "2", "--out", str(out)])
    assert _snapshot(out) == before

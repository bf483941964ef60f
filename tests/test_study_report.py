"""The study report on a fixed data set (a study folder written in the runner's file format): its numbers match
scipy and numpy computed directly, and it has every section, table and plot."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from app.tools.study.main import main
from app.tools.study.questionnaires import TLX_KEYS
from app.tools.study.report import SECTIONS
from app.tools.study.stats import holm

IFACES = {"master_arm": "Master Arm", "joystick": "Joystick", "sensor": "Sensor"}
PIDS = ["P1", "P2", "P3", "P4", "P5", "P6"]
# time on task [s] per participant x interface (pin task); None = failure at the 120 s cap
TIMES = [[40.0, 55.0, None], [38.5, 61.0, 90.0], [52.0, 50.0, 101.0], [45.0, 70.5, 88.0], [60.0, 58.0, None],
         [41.0, 66.0, 97.5]]
TLX = [[30, 45, 70], [25, 50, 65], [40, 35, 80], [35, 55, 60], [50, 45, 75], [20, 40, 85]]  # all six scales
SUS = {"master_arm": [4, 2] * 5, "joystick": [3] * 10, "sensor": [2, 4] * 5}  # 75, 50, 25


def _trial(rnd: str, pid: str, iface: str, t: float | None, tlx: int, collisions: int) -> dict:
    return {"participant": pid, "round": rnd, "interface_label": IFACES[iface], "task_label": "Pin place",
            "trial": {"index": 1, "stem": f"01-{iface}+pin", "practice": False, "repetition": 0, "seed": 1,
                      "condition": f"{iface}+pin", "interface": iface, "task": "pin", "levels": {}},
            "metrics": {"success": t is not None, "completion_time_s": t, "sim_time_s": t or 120.0,
                        "collisions": collisions, "peak_contact_force_N": 100.0 * collisions + 10.0,
                        "end_reason": "success" if t else "duration", "mean_cosine": 0.99,
                        "off_axis_ratio": 0.01},
            "answers": {"tlx": dict.fromkeys(TLX_KEYS, tlx), "tlx_overall": float(tlx), "positives": "easy enough",
                        "negatives": ""}}


@pytest.fixture(scope="module")
def study(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("study")
    conds = [f"{i}+pin" for i in IFACES]
    rounds = {"mk1": PIDS, "mk2": PIDS[:2]}
    design = {"study": "fixed", "conditions": conds, "repetitions": 1, "practice": 0,
              "rounds": {r: {"label": r, "order": "conditions", "rows": 6, "balanced": len(p) == 6,
                             "participants": {pid: {"row": k, "trials": []} for k, pid in enumerate(p)}}
                         for r, p in rounds.items()}}
    (root / "design.json").write_text(json.dumps(design))
    for rnd, pids in rounds.items():
        for k, pid in enumerate(pids):
            folder = root / rnd / pid
            folder.mkdir(parents=True)
            (folder / "participant.json").write_text(json.dumps({"id": pid, "trade": "Fitter"}))
            for j, iface in enumerate(IFACES):
                shift = 5.0 if rnd == "mk2" else 0.0
                t = TIMES[k][j] - shift if TIMES[k][j] is not None else None
                record = _trial(rnd, pid, iface, t, TLX[k][j], collisions=j)
                (folder / f"0{j + 1}-{iface}+pin.answers.json").write_text(json.dumps(record))
            prefer = "joystick" if rnd == "mk2" else "master_arm"
            final = {"participant": pid, "round": rnd, "interfaces": IFACES,
                     "overall": {"simplest": "master_arm", "simplest_why": "", "most_accurate": "master_arm",
                                 "preferred": prefer, "preferred_why": "it does what you want",
                                 "least_preferred": "sensor", "feature_1": "grip", "feature_2": "speed"},
                     "sus": {i: {"items": v, "score": {"master_arm": 75.0, "joystick": 50.0, "sensor": 25.0}[i]}
                             for i, v in SUS.items()}}
            (folder / "final.answers.json").write_text(json.dumps(final))
    assert main(["report", str(root)]) == 0
    return root


def _summary(study: Path) -> dict:
    return json.loads((study / "report" / "summary.json").read_text())


def test_friedman_and_holm_wilcoxon_match_scipy(study: Path) -> None:
    tests = {(t["round"], t["measure"]): t for t in _summary(study)["tests"]}
    time = np.array([[v if v is not None else 120.0 for v in row] for row in TIMES])
    tlx = np.array(TLX, dtype=float)
    for measure, data in (("time_on_task_s", time), ("tlx_overall", tlx)):
        got = tests[("mk1", measure)]
        assert got["interfaces"] == list(IFACES) and got["participants"] == PIDS
        ref = stats.friedmanchisquare(*data.T)
        assert got["friedman"]["statistic"] == pytest.approx(ref.statistic)
        assert got["friedman"]["p"] == pytest.approx(ref.pvalue)
        assert got["friedman"]["kendall_w"] == pytest.approx(ref.statistic / (6 * 2))
        raw = [stats.wilcoxon(data[:, a], data[:, b]).pvalue for a, b in ((0, 1), (0, 2), (1, 2))]
        assert [p["p"] for p in got["pairs"]] == pytest.approx(raw)
        assert [p["p_holm"] for p in got["pairs"]] == pytest.approx(holm(raw))
        assert [(p["a"], p["b"]) for p in got["pairs"]] == [("master_arm", "joystick"), ("master_arm", "sensor"),
                                                           ("joystick", "sensor")]
    assert tests[("mk2", "tlx_overall")]["friedman"] is not None  # two participants, three interfaces


def test_holm_adjustment_by_hand() -> None:
    assert holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert holm([0.5, 0.001]) == pytest.approx([0.5, 0.002])
    assert holm([0.2, 0.3, 0.01]) == pytest.approx([0.4, 0.4, 0.03])  # monotone in the sorted order
    assert holm([0.9, 0.8, 0.7]) == pytest.approx([1.0, 1.0, 1.0])


def test_condition_summaries_match_numpy(study: Path) -> None:
    conds = {(c["round"], c["interface"]): c for c in _summary(study)["conditions"]}
    sensor = conds[("mk1", "sensor")]
    done = [row[2] for row in TIMES if row[2] is not None]
    assert sensor["success_rate"] == pytest.approx(4 / 6)
    assert sensor["completion_median_s"] == pytest.approx(np.median(done))
    assert sensor["completion_iqr_s"] == pytest.approx(np.percentile(done, 75) - np.percentile(done, 25))
    assert sensor["time_on_task_median_s"] == pytest.approx(np.median([90.0, 101.0, 88.0, 97.5, 120.0, 120.0]))
    assert sensor["collisions_total"] == 12 and sensor["peak_force_median_N"] == pytest.approx(210.0)
    assert sensor["tlx_mean"] == pytest.approx(np.mean([r[2] for r in TLX]))
    assert sensor["tlx_sd"] == pytest.approx(np.std([r[2] for r in TLX], ddof=1))
    assert sensor["tlx_scales"]["frustration"] == pytest.approx(np.mean([r[2] for r in TLX]))
    assert conds[("mk2", "master_arm")]["completion_median_s"] == pytest.approx(np.median([35.0, 33.5]))
    summary = _summary(study)
    sus = {(s["round"], s["interface"]): s["mean"] for s in summary["sus"]}
    assert sus[("mk1", "master_arm")] == 75.0 and sus[("mk2", "sensor")] == 25.0
    prefs = {(p["round"], p["interface"]): p for p in summary["preferences"]}
    assert prefs[("mk1", "master_arm")]["preferred"] == 6 and prefs[("mk2", "joystick")]["preferred"] == 2
    assert prefs[("mk1", "sensor")]["least_preferred"] == 6


def test_report_has_every_section_table_and_plot(study: Path) -> None:
    md = (study / "report" / "report.md").read_text()
    page = (study / "report" / "report.html").read_text()
    for title in SECTIONS:
        assert f"\n## {title}\n" in md and f"<h2>{title}</h2>" in page.replace("&#x27;", "'"), title
    assert "| mk1 | Sensor | pin | - | 6 | 67% |" in md  # the per-condition row
    assert "| joystick_interface" not in md and "it does what you want" in md
    for name in ("box_time_mk1.png", "box_tlx_mk1.png", "tlx_profile_mk1.png", "box_time_mk2.png", "rounds.png"):
        assert (study / "report" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
        assert f"]({name})" in md and f'src="{name}"' in page
    rounds = md.split("## Rounds compared")[1].split("## ")[0]
    assert "| master_arm+pin | 100% | 43.0 | 33.3 | 100% | 34.2 | 27.5 |" in rounds

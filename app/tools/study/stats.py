"""Statistics of a study folder: per-condition summaries, SUS, preferences, Friedman and Holm-Wilcoxon tests.

Measured trials only (practice trials are excluded). Completion time is summarised over successful trials;
the tests compare *time on task*, which is the completion time of a success and the session's length (the cap)
of a failure, so every participant contributes a value for every interface. A participant's value per interface
is the mean over repetitions; participants missing an interface are left out of that test (complete blocks).
Friedman needs at least three interfaces and two participants; the pairwise Wilcoxon signed-rank tests
(two-sided, two participants or more) are Holm-corrected within each measure and cell.
"""

from __future__ import annotations

import itertools
import json
import warnings
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from app.core.errors import ConfigError
from app.tools.study.questionnaires import PREFERENCE_KEYS, TLX_KEYS

MEASURES = (("time_on_task_s", "time on task [s]"), ("tlx_overall", "raw TLX"))


def load_study(folder: Path) -> tuple[dict[str, Any], list[dict[str, Any]], list[dict[str, Any]], dict]:
    """(design, measured trial records, final answers, profiles by (round, participant)) of a study folder."""
    path = folder / "design.json"
    if not path.is_file():
        raise ConfigError(f"{folder} is not a study folder (no design.json); pass the --out folder of study run")
    design = json.loads(path.read_text())
    trials, finals, profiles = [], [], {}
    for rnd in design["rounds"]:
        for pdir in sorted(p for p in (folder / rnd).glob("*") if p.is_dir()):
            if (pdir / "participant.json").is_file():
                profiles[(rnd, pdir.name)] = json.loads((pdir / "participant.json").read_text())
            for f in sorted(pdir.glob("*.answers.json")):
                data = json.loads(f.read_text())
                if f.name == "final.answers.json":
                    finals.append(data)
                elif not data["trial"]["practice"]:
                    trials.append(data)
    return design, trials, finals, profiles


def time_on_task(record: dict[str, Any]) -> float:
    m = record["metrics"]
    return float(m["completion_time_s"]) if m.get("success") and m.get("completion_time_s") is not None \
        else float(m["sim_time_s"])


def _q(values: list[float], q: float) -> float | None:
    return float(np.percentile(values, q)) if values else None


def condition_summary(trials: list[dict[str, Any]]) -> dict[str, Any]:
    """The summary of one condition's trials (see the module docstring)."""
    m = [t["metrics"] for t in trials]
    done = [float(x["completion_time_s"]) for x in m if x.get("success") and x.get("completion_time_s") is not None]
    tlx = [t["answers"]["tlx_overall"] for t in trials]
    cos = [x["mean_cosine"] for x in m if x.get("mean_cosine") is not None]
    off = [x["off_axis_ratio"] for x in m if x.get("off_axis_ratio") is not None]
    force = [float(x.get("peak_contact_force_N") or 0.0) for x in m]
    return {"trials": len(trials), "participants": len({t["participant"] for t in trials}),
            "success_rate": sum(bool(x.get("success")) for x in m) / len(m),
            "completion_median_s": _q(done, 50), "completion_q1_s": _q(done, 25), "completion_q3_s": _q(done, 75),
            "completion_iqr_s": _q(done, 75) - _q(done, 25) if done else None,
            "time_on_task_median_s": _q([time_on_task(t) for t in trials], 50),
            "collisions_mean": float(np.mean([x.get("collisions") or 0 for x in m])),
            "collisions_total": int(sum(x.get("collisions") or 0 for x in m)),
            "peak_force_median_N": _q(force, 50), "peak_force_max_N": max(force),
            "tracking_cosine_mean": float(np.mean(cos)) if cos else None,
            "off_axis_ratio_median": _q(off, 50),
            "tlx_mean": float(np.mean(tlx)), "tlx_sd": float(np.std(tlx, ddof=1)) if len(tlx) > 1 else None,
            "tlx_scales": {k: float(np.mean([t["answers"]["tlx"][k] for t in trials])) for k in TLX_KEYS}}


def holm(pvalues: list[float]) -> list[float]:
    """Holm-Bonferroni adjusted p-values, in the order given."""
    m, order = len(pvalues), np.argsort(pvalues, kind="stable")
    adjusted, running = [0.0] * m, 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * pvalues[i]))
        adjusted[i] = running
    return adjusted


def _blocks(trials: list[dict[str, Any]], measure: str, interfaces: list[str]) -> tuple[list[str], np.ndarray]:
    """Participants with every interface, and their per-interface means (participants x interfaces)."""
    values: dict[str, dict[str, list[float]]] = {}
    for t in trials:
        v = time_on_task(t) if measure == "time_on_task_s" else float(t["answers"]["tlx_overall"])
        values.setdefault(t["participant"], {}).setdefault(t["trial"]["interface"], []).append(v)
    pids = sorted(p for p, d in values.items() if all(i in d for i in interfaces))
    return pids, np.array([[np.mean(values[p][i]) for i in interfaces] for p in pids]).reshape(len(pids),
                                                                                              len(interfaces))


def compare_interfaces(trials: list[dict[str, Any]], measure: str, interfaces: list[str]) -> dict[str, Any]:
    """Friedman across ``interfaces`` and Holm-corrected pairwise Wilcoxon for one cell's trials."""
    present = {t["trial"]["interface"] for t in trials}
    interfaces = [i for i in interfaces if i in present]
    pids, data = _blocks(trials, measure, interfaces)
    out: dict[str, Any] = {"interfaces": interfaces, "participants": pids, "friedman": None, "pairs": []}
    if len(interfaces) >= 3 and len(pids) >= 2:
        if np.ptp(data, axis=1).max() == 0:  # every participant's values tie: no ranking to test
            out["friedman"] = {"statistic": 0.0, "p": 1.0, "kendall_w": 0.0}
        else:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                res = stats.friedmanchisquare(*data.T)
            w = float(res.statistic) / (len(pids) * (len(interfaces) - 1))
            out["friedman"] = {"statistic": float(res.statistic), "p": float(res.pvalue), "kendall_w": w}
    pairs = []
    for a, b in itertools.combinations(range(len(interfaces)) if len(pids) >= 2 else (), 2):
        diff = data[:, a] - data[:, b]
        if np.all(diff == 0):
            pairs.append((a, b, 0.0, 1.0))
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            res = stats.wilcoxon(data[:, a], data[:, b])
        pairs.append((a, b, float(res.statistic), float(res.pvalue)))
    for (a, b, w, p), p_holm in zip(pairs, holm([p for *_, p in pairs]), strict=True):
        out["pairs"].append({"a": interfaces[a], "b": interfaces[b], "statistic": w, "p": p, "p_holm": p_holm,
                             "median_difference": float(np.median(data[:, a] - data[:, b]))})
    return out


def analyse(design: dict[str, Any], trials: list[dict[str, Any]], finals: list[dict[str, Any]]) -> dict[str, Any]:
    """Everything the report shows, JSON-ready (written as ``summary.json`` beside it)."""
    out: dict[str, Any] = {"conditions": [], "sus": [], "preferences": [], "tests": []}
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for t in trials:
        groups.setdefault((t["round"], t["trial"]["condition"]), []).append(t)
    for rnd in design["rounds"]:
        for cond in design["conditions"]:
            if (rnd, cond) in groups:
                g = groups[(rnd, cond)]
                out["conditions"].append({"round": rnd, "condition": cond, "interface": g[0]["trial"]["interface"],
                                          "interface_label": g[0]["interface_label"], "task": g[0]["trial"]["task"],
                                          "levels": g[0]["trial"]["levels"], **condition_summary(g)})
        order = list(dict.fromkeys(c.split("+", 1)[0] for c in design["conditions"]))  # interfaces
        cells: dict[str, list[dict[str, Any]]] = {c.split("+", 1)[1]: [] for c in design["conditions"]}
        for t in trials:
            if t["round"] == rnd:
                cells.setdefault(t["trial"]["condition"].split("+", 1)[1], []).append(t)
        for cell, cell_trials in ((c, ts) for c, ts in cells.items() if ts):
            for measure, _ in MEASURES:
                out["tests"].append({"round": rnd, "cell": cell, "measure": measure,
                                     **compare_interfaces(cell_trials, measure, order)})
        rfinals = [f for f in finals if f["round"] == rnd]
        names = list(dict.fromkeys(n for f in rfinals for n in f["interfaces"]))
        names.sort(key=lambda n: order.index(n) if n in order else len(order))
        for name in names:
            scores = [f["sus"][name]["score"] for f in rfinals if name in f["sus"]]
            label = next(f["interfaces"][name] for f in rfinals if name in f["interfaces"])
            out["sus"].append({"round": rnd, "interface": name, "interface_label": label, "n": len(scores),
                               "mean": float(np.mean(scores)), "sd": float(np.std(scores, ddof=1))
                               if len(scores) > 1 else None, "median": float(np.median(scores))})
            out["preferences"].append({"round": rnd, "interface": name, "interface_label": label,
                                       **{k: sum(f["overall"].get(k) == name for f in rfinals)
                                          for k in PREFERENCE_KEYS}})
    return out

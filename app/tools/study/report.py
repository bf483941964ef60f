"""``python main.py study report DIR [--out REPORT]``: the study's tables, tests and plots, Markdown and HTML.

Writes ``report.md``, ``report.html``, ``summary.json`` (every number shown, from
:func:`app.tools.study.stats.analyse`) and the PNG plots into REPORT (default ``DIR/report``). The report is
derived data: running it again replaces these files and nothing else.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from app.tools.study.questionnaires import OVERALL_TEXT, PREFERENCE_KEYS, TLX_SCALES
from app.tools.study.render import Section, cell, html_page, markdown
from app.tools.study.stats import MEASURES, analyse, load_study

SECTIONS = ("Design", "Participants", "Trial order", "Results per condition", "Workload (raw NASA-TLX)",
            "System Usability Scale", "Preferences", "Statistical tests", "Rounds compared",
            "Comments regarding the interfaces", "Answers to the overall questions", "Plots")


def _p(value: float | None) -> str:
    return "-" if value is None else ("< 0.001" if value < 0.001 else f"{value:.3f}")


def _design(design: dict[str, Any], trials: list[dict], profiles: dict) -> list[Section]:
    lines = [f"Study **{design['study']}**: {len(design['conditions'])} conditions "
             f"({', '.join(design['conditions'])}), {design['repetitions']} repetition(s), {design['practice']} "
             f"practice trial(s) per interface; {len(trials)} measured trials in the folder."]
    order_rows = []
    for name, rnd in design["rounds"].items():
        n = len(rnd["participants"])
        lines.append(f"Round **{name}** ({rnd['label']}): {n} participant(s), balanced Latin square over "
                     f"{rnd['order']} with {rnd['rows']} rows; " + ("fully counterbalanced." if n % rnd["rows"] == 0
                     else f"not fully counterbalanced ({n} is not a multiple of {rnd['rows']} rows)."))
        for pid, entry in rnd["participants"].items():
            order_rows.append([name, pid, entry["row"], " → ".join(
                t["condition"] + (" (practice)" if t["practice"] else "") for t in entry["trials"])])
    keys = ["trade", "machinery_qualifications", "computer_literacy"]
    free = sorted({k for p in profiles.values() for k in p} - {"id", *keys})
    people = [[r, pid, *(p.get(k) for k in keys), *(p.get(k) for k in free)] for (r, pid), p in profiles.items()]
    return [Section("Design", lines),
            Section("Participants", tables=[(["round", "participant", "trade", "machinery qualifications",
                                               "computer literacy", *free], people)]),
            Section("Trial order", ["Each participant's trials as run (from design.json)."],
                    [(["round", "participant", "square row", "order"], order_rows)])]


def _results(summary: dict[str, Any]) -> list[Section]:
    conds = summary["conditions"]
    rows = [[c["round"], c["interface_label"], c["task"], cell(c["levels"]) if c["levels"] else "-", c["trials"],
             f"{100 * c['success_rate']:.0f}%", c["completion_median_s"], c["completion_iqr_s"],
             c["collisions_mean"], c["peak_force_median_N"], c["tracking_cosine_mean"], c["off_axis_ratio_median"],
             c["tlx_mean"], c["tlx_sd"]] for c in conds]
    tlx = [[c["round"], c["interface_label"], c["task"], *(c["tlx_scales"][k] for k, *_ in TLX_SCALES), c["tlx_mean"]]
           for c in conds]
    sus = [[s["round"], s["interface_label"], s["n"], s["mean"], s["sd"], s["median"]] for s in summary["sus"]]
    pref = [[p["round"], p["interface_label"], *(p[k] for k in PREFERENCE_KEYS)] for p in summary["preferences"]]
    return [
        Section("Results per condition", ["Completion time over successful trials (median, IQR); peak contact "
                                          "force median over trials; tracking: mean cosine between commanded and "
                                          "achieved twist, and the off-axis ratio (median)."],
                [(["round", "interface", "task", "levels", "trials", "success", "completion median [s]",
                   "completion IQR [s]", "collisions (mean)", "peak contact force [N]", "tracking cosine",
                   "off-axis ratio", "TLX mean", "TLX sd"], rows)]),
        Section("Workload (raw NASA-TLX)", ["Mean of each scale (0-100; performance 0 = perfect) and the raw TLX, "
                                            "the unweighted mean of the six."],
                [(["round", "interface", "task", *(t for _, t, *_ in TLX_SCALES), "raw TLX"], tlx)]),
        Section("System Usability Scale", ["SUS 0-100 per interface, asked at the end of each round."],
                [(["round", "interface", "n", "mean", "sd", "median"], sus)]),
        Section("Preferences", ["How often each interface was named in the overall questions: "
                                + "; ".join(f"{k}: \"{t}\"" for k, t in OVERALL_TEXT[:4])],
                [(["round", "interface", *PREFERENCE_KEYS], pref)])]


def _tests(summary: dict[str, Any]) -> Section:
    label = dict(MEASURES)
    fried, pairs = [], []
    for t in summary["tests"]:
        f = t["friedman"]
        fried.append([t["round"], t["cell"], label[t["measure"]], len(t["participants"]), len(t["interfaces"]),
                      f["statistic"] if f else None, _p(f["p"]) if f else "n/a", f["kendall_w"] if f else None])
        pairs += [[t["round"], t["cell"], label[t["measure"]], f"{p['a']} vs {p['b']}", p["median_difference"],
                   p["statistic"], _p(p["p"]), _p(p["p_holm"])] for p in t["pairs"]]
    return Section("Statistical tests", [
        "Friedman test across interfaces (complete blocks: participants who used every interface; needs 3+ "
        "interfaces and 2+ participants, else n/a) and pairwise Wilcoxon signed-rank tests (two-sided, exact for "
        "small samples), Holm-corrected. Time on task counts a failure at its time cap."],
        [(["round", "cell", "measure", "participants", "interfaces", "chi²", "p", "Kendall's W"], fried),
         (["round", "cell", "measure", "pair", "median difference", "W", "p", "p (Holm)"], pairs)])


def _rounds(summary: dict[str, Any], rounds: list[str]) -> Section:
    if len(rounds) < 2:
        return Section("Rounds compared", ["The plan has one round; name several [[rounds]] (e.g. the Mk I and the "
                                           "redesigned Mk II joystick) to compare them here."])
    table = {(c["round"], c["condition"]): c for c in summary["conditions"]}
    conds = list(dict.fromkeys(c["condition"] for c in summary["conditions"]))
    rows = []
    for cond in conds:
        row: list[Any] = [cond]
        for r in rounds:
            c = table.get((r, cond))
            row += [f"{100 * c['success_rate']:.0f}%" if c else None, c["time_on_task_median_s"] if c else None,
                    c["tlx_mean"] if c else None]
        rows.append(row)
    sus = {(s["round"], s["interface"]): s for s in summary["sus"]}
    pref = {(p["round"], p["interface"]): p for p in summary["preferences"]}
    names = list(dict.fromkeys(s["interface"] for s in summary["sus"]))
    iface_rows = [[n, *(v for r in rounds for v in ((sus[(r, n)]["mean"] if (r, n) in sus else None),
                                                      (pref[(r, n)]["preferred"] if (r, n) in pref else None)))]
                  for n in names]
    return Section("Rounds compared", ["Each condition in each round (descriptive: rounds may have different "
                                       "participants, as the dissertation's retest had one operator)."],
                   [(["condition", *(f"{r} {h}" for r in rounds for h in ("success", "median time [s]", "TLX"))],
                     rows),
                    (["interface", *(f"{r} {h}" for r in rounds for h in ("SUS", "preferred"))], iface_rows)])


def _words(trials: list[dict], finals: list[dict]) -> list[Section]:
    comments: dict[tuple[str, str], list[str]] = {}
    for t in trials:
        key = (t["round"], t["interface_label"])
        for side in ("positives", "negatives"):
            text = t["answers"].get(side, "").strip()
            if text:
                comments.setdefault((*key, side), []).append(f"{text} ({t['participant']})")
    keys = sorted({k[:2] for k in comments})
    rows = [[r, i, " • ".join(comments.get((r, i, "positives"), [])) or "Nil",
             " • ".join(comments.get((r, i, "negatives"), [])) or "Nil"] for r, i in keys]
    answers = []
    for f in finals:
        o, labels = f["overall"], f["interfaces"]
        answers.append([f["round"], f["participant"], *(
            f"{labels.get(o.get(k), o.get(k))}" + (f": {o[k + '_why']}" if o.get(k + "_why") else "")
            for k in PREFERENCE_KEYS), f"{o.get('feature_1', '')}; {o.get('feature_2', '')}"])
    return [Section("Comments regarding the interfaces", tables=[(["round", "interface", "positives", "negatives"],
                                                                   rows)]),
            Section("Answers to the overall questions", [f"{i}. {t}" for i, (_, t) in enumerate(OVERALL_TEXT, 1)],
                    [(["round", "participant", "1", "2", "3", "4", "5"], answers)])]


def build_report(folder: Path, out: Path) -> tuple[list[Section], dict[str, Any]]:
    """Analyse the study in ``folder`` and write the report into ``out``; returns its sections and numbers."""
    from app.tools.study.plots import box_plots, rounds_plot, tlx_profile

    design, trials, finals, profiles = load_study(folder)
    summary = analyse(design, trials, finals)
    rounds = [r for r in design["rounds"] if any(t["round"] == r for t in trials)]
    out.mkdir(parents=True, exist_ok=True)
    images = [i for r in rounds for i in (*box_plots(trials, r, design["conditions"], out),
                                          tlx_profile(summary["conditions"], r, out))]
    if len(rounds) > 1:
        images.append(rounds_plot(summary["conditions"], rounds, out))
    sections = [*_design(design, trials, profiles), *_results(summary), _tests(summary), _rounds(summary, rounds),
                *_words(trials, finals), Section("Plots", images=images)]
    title = f"Operator trials: {design['study']}"
    (out / "report.md").write_text(markdown(title, sections))
    (out / "report.html").write_text(html_page(title, sections))
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return sections, summary

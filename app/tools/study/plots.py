"""PNG plots of ``study report`` (matplotlib, Agg): box plots per interface and task, TLX profiles, rounds."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # the Agg backend is chosen above, before pyplot loads
import numpy as np

from app.tools.study.questionnaires import TLX_SCALES
from app.tools.study.stats import time_on_task

COLOURS = ("#1a73e8", "#e8710a", "#188038", "#a142f4", "#d93025", "#12b5cb")


def _cells(trials: list[dict[str, Any]], order: list[str]) -> dict[str, dict[str, list[dict[str, Any]]]]:
    """cell (task[+levels]) -> interface label -> trials, in the design's condition ``order``."""
    out: dict[str, dict[str, list[dict[str, Any]]]] = {}
    for t in sorted(trials, key=lambda t: order.index(t["trial"]["condition"])):
        cell = t["trial"]["condition"].split("+", 1)[1]
        out.setdefault(cell, {}).setdefault(t["interface_label"], []).append(t)
    return out


def box_plots(trials: list[dict[str, Any]], rnd: str, order: list[str], out: Path) -> list[str]:
    """Time on task and raw TLX per interface, one panel per task; one dot per trial (green: success)."""
    cells = _cells([t for t in trials if t["round"] == rnd], order)
    names = []
    for key, ylabel, file in (("time", "time on task [s] (failures at the cap)", f"box_time_{rnd}.png"),
                              ("tlx", "raw NASA-TLX (0-100)", f"box_tlx_{rnd}.png")):
        fig, axes = plt.subplots(1, max(1, len(cells)), figsize=(5 * max(1, len(cells)), 4), dpi=110, squeeze=False)
        for ax, (cell, by_iface) in zip(axes[0], cells.items(), strict=False):
            labels = list(by_iface)
            data = [[time_on_task(t) if key == "time" else t["answers"]["tlx_overall"] for t in by_iface[lab]]
                    for lab in labels]
            ax.boxplot(data, tick_labels=labels, widths=0.5, showfliers=False)
            for i, lab in enumerate(labels):
                ok = [bool(t["metrics"].get("success")) for t in by_iface[lab]]
                x = np.full(len(data[i]), i + 1.0) + np.linspace(-0.08, 0.08, len(data[i]))
                ax.scatter(x, data[i], c=["#188038" if s else "#d93025" for s in ok], zorder=3, s=18)
            ax.set_title(cell)
            ax.set_ylabel(ylabel)
            if key == "tlx":
                ax.set_ylim(0, 100)
            ax.tick_params(axis="x", labelrotation=15)
        fig.suptitle(f"{rnd}: {'time on task' if key == 'time' else 'workload'} by interface "
                     "(green: success, red: failure)")
        fig.tight_layout()
        fig.savefig(out / file)
        plt.close(fig)
        names.append(file)
    return names


def tlx_profile(conditions: list[dict[str, Any]], rnd: str, out: Path) -> str:
    """Mean of each TLX scale per interface (over its tasks), as grouped bars."""
    by_iface: dict[str, list[dict[str, float]]] = {}
    for c in conditions:
        if c["round"] == rnd:
            by_iface.setdefault(c["interface_label"], []).append(c["tlx_scales"])
    fig, ax = plt.subplots(figsize=(9, 4), dpi=110)
    width = 0.8 / max(1, len(by_iface))
    for j, (label, rows) in enumerate(by_iface.items()):
        means = [float(np.mean([r[k] for r in rows])) for k, *_ in TLX_SCALES]
        ax.bar(np.arange(len(TLX_SCALES)) + j * width, means, width, label=label, color=COLOURS[j % len(COLOURS)])
    ax.set_xticks(np.arange(len(TLX_SCALES)) + width * (len(by_iface) - 1) / 2, [t for _, t, *_ in TLX_SCALES])
    ax.set_ylim(0, 100)
    ax.set_ylabel("mean rating (0-100; performance: 0 = perfect)")
    ax.set_title(f"{rnd}: NASA-TLX profile per interface")
    ax.legend()
    fig.tight_layout()
    name = f"tlx_profile_{rnd}.png"
    fig.savefig(out / name)
    plt.close(fig)
    return name


def rounds_plot(conditions: list[dict[str, Any]], rounds: list[str], out: Path) -> str:
    """Median time on task and mean TLX per condition, one bar per round."""
    conds = list(dict.fromkeys(c["condition"] for c in conditions))
    table = {(c["round"], c["condition"]): c for c in conditions}
    fig, axes = plt.subplots(1, 2, figsize=(12, 4), dpi=110)
    width = 0.8 / len(rounds)
    for ax, key, ylabel in ((axes[0], "time_on_task_median_s", "median time on task [s]"),
                            (axes[1], "tlx_mean", "mean raw TLX")):
        for j, rnd in enumerate(rounds):
            values = [table[(rnd, c)][key] if (rnd, c) in table else np.nan for c in conds]
            ax.bar(np.arange(len(conds)) + j * width, values, width, label=rnd, color=COLOURS[j % len(COLOURS)])
        ax.set_xticks(np.arange(len(conds)) + width * (len(rounds) - 1) / 2, conds, rotation=20, ha="right",
                      fontsize=8)
        ax.set_ylabel(ylabel)
        ax.legend()
    fig.suptitle("Conditions across rounds")
    fig.tight_layout()
    fig.savefig(out / "rounds.png")
    plt.close(fig)
    return "rounds.png"

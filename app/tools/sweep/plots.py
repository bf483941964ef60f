"""One PNG per sweep axis: completion time, twist tracking and limiter time (box per value, one dot per run)
and the success rate (bar per value). matplotlib, Agg backend (no display needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # the Agg backend is chosen above, before pyplot loads

PANELS = (("completion_time_s", "completion time [s]"), ("tracking_cosine", "twist tracking (mean cos)"),
          ("limiter_time_s", "limiter time [s]"))


def _boxes(ax: plt.Axes, groups: list[list[float]], ylabel: str) -> None:
    for i, v in enumerate(groups):
        if v:
            ax.boxplot([v], positions=[i], widths=0.5, showfliers=False)
            ax.scatter([i] * len(v), v, s=10, color="#174ea6", zorder=3)
        else:
            ax.text(i, 0.5, "n/a", ha="center", va="center", color="gray", transform=ax.get_xaxis_transform())
    ax.set_ylabel(ylabel)


def plot_axis(axis: str, labels: list[str], panels: dict[str, list[list[float]]], rates: list[float | None],
              runs: int, out: Path) -> str:
    """Write ``axis_<axis>.png`` into ``out``; returns the file name.

    Args:
        labels: one per axis value; panels: metric key of :data:`PANELS` -> one list of run values per axis value;
        rates: success rate per axis value (None: no run ended normally); runs: rows the plot stands for.
    """
    fig, axes = plt.subplots(2, 2, figsize=(9, 6.5), dpi=100)
    for ax, (key, ylabel) in zip(axes.flat, PANELS, strict=False):
        _boxes(ax, panels[key], ylabel)
    bar = axes.flat[3]
    bar.bar(range(len(labels)), [r or 0.0 for r in rates], color="#8ab4f8", edgecolor="#1a73e8")
    for i, rate in enumerate(rates):
        bar.text(i, rate or 0.0, "n/a" if rate is None else f"{100 * rate:.0f}%", ha="center", va="bottom")
    bar.set_ylim(0, 1.1)
    bar.set_ylabel("success rate")
    for ax in axes.flat:
        ax.set_xticks(range(len(labels)), labels, rotation=20 if max(map(len, labels), default=0) > 8 else 0)
        ax.set_xlabel(axis)
    fig.suptitle(f"Sweep by {axis} ({runs} runs)")
    fig.tight_layout()
    name = f"axis_{axis}.png"
    fig.savefig(out / name)
    plt.close(fig)
    return name

"""PNG plots of the ``bench hydraulics`` results, one per Appendix B figure they reproduce."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _lines(ax: Any, runs: dict[str, Any], x: str, y: str, title: str, xlabel: str, ylabel: str) -> None:
    for label, series in runs.items():
        ax.plot(series[x], series[y], label=label, lw=1.2)
    ax.set_title(title)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)


def write_plots(results: dict[str, Any], folder: Path) -> list[Path]:
    """Write b1.png ... b4_bang_bang.png into ``folder``; returns the paths."""
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    for ax, (model, runs) in zip(axes, results["b1"].items(), strict=True):
        _lines(ax, {f"{m} kg": r for m, r in runs.items()}, "t_s", "x_m", f"B.1 {model} model", "time [s]",
               "stroke x [m] (up +)")
    out.append(_save(fig, folder / "b1_models.png"))
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    b2, b3 = results["b2"], results["b3"]
    _lines(axes[0], {"stroke x [m]": {"t": b2["t_s"], "v": b2["x_m"]}, "stroke speed [m/s]":
                     {"t": b2["t_s"], "v": b2["v_mps"]}, "angle [rad]": {"t": b2["t_s"], "v": b2["q_rad"]},
                     "angle speed [rad/s]": {"t": b2["t_s"], "v": b2["qd_radps"]}}, "t", "v",
           "B.2 cylinder-driven joint, step spool", "time [s]", "")
    _lines(axes[1], {"motor angle [rad]": {"t": b3["t_s"], "v": b3["motor_rad"]}, "motor speed [rad/s]":
                     {"t": b3["t_s"], "v": b3["motor_radps"]}, "joint angle [rad]": {"t": b3["t_s"], "v": b3["q_rad"]},
                     "joint speed [rad/s]": {"t": b3["t_s"], "v": b3["qd_radps"]}}, "t", "v",
           "B.3 motor-driven joint 4:1, step spool", "time [s]", "")
    out.append(_save(fig, folder / "b2_b3_joints.png"))
    b4 = results["b4"]
    fig, ax = plt.subplots(figsize=(7, 4))
    _lines(ax, b4["pid_gains"], "t_s", "q_rad", "B.4.1 PID gains (tuned: P, I, D trials)", "time [s]", "angle [rad]")
    out.append(_save(fig, folder / "b4_pid_gains.png"))
    fig, axes = plt.subplots(1, 2, figsize=(12, 4))
    for ax, key in zip(axes, ("tuned_pid", "low_gain_p"), strict=True):
        _lines(ax, {f"{hz} Hz": runs[key] for hz, runs in b4["sampling"].items()}, "t_s", "q_rad",
               f"B.4.1.4 {key.replace('_', ' ')} vs sampling rate", "time [s]", "angle [rad]")
    out.append(_save(fig, folder / "b4_sampling.png"))
    fig, axes = plt.subplots(1, 2, figsize=(12, 4))
    _lines(axes[0], b4["state_feedback"], "t_s", "q_rad", "B.4.2 state feedback", "time [s]", "angle [rad]")
    _lines(axes[1], b4["sliding_mode"], "e_rad", "qd_radps", "B.4.4 sliding mode, phase plane", "error e [rad]",
           "speed [rad/s]")
    out.append(_save(fig, folder / "b4_state_sliding.png"))
    fig, ax = plt.subplots(figsize=(7, 4))
    _lines(ax, {f"{hz} Hz": r for hz, r in b4["bang_bang_sampling"].items()}, "t_s", "q_rad",
           "B.4.5 bang-bang vs sampling rate", "time [s]", "angle [rad]")
    out.append(_save(fig, folder / "b4_bang_bang.png"))
    return out

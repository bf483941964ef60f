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


def write_tracking_plots(diagnosis: dict[str, dict[str, float]], traces: dict[str, list[Any]],
                         out: Path) -> list[Path]:
    """``bench tracking --diagnose``: the per-tick tool speed of rate against damped, its spectrum, and the
    off-axis ratio with each suspect removed."""
    import numpy as np

    out.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(3, 1, figsize=(12, 9))
    spectra = {}
    for ax, name in zip(axes[:2], ("rate", "damped"), strict=True):
        t0 = 0.0
        for i, got in enumerate(traces[name][:12]):
            axis, sign = i // 2, 1.0 if i % 2 == 0 else -1.0
            u = np.zeros(6)
            u[axis] = sign
            along = got @ u
            across = np.linalg.norm(got - along[:, None] * u, axis=1)
            t = t0 + 0.01 * np.arange(len(got))
            ax.plot(t, along, color="#1a73e8", lw=0.8, label="along the command" if i == 0 else None)
            ax.plot(t, across, color="#d93025", lw=0.8, label="across (off-axis)" if i == 0 else None)
            ax.text(t0 + 0.1, 0.66, "xyzXYZ"[axis] + ("+" if sign > 0 else "-"), fontsize=8)
            t0 = t[-1] + 0.01
            steady = along[50:] - along[50:].mean()
            spectra.setdefault(name, []).append(np.abs(np.fft.rfft(steady * np.hanning(len(steady)))))
        ax.set_ylim(-0.05, 0.75)
        ax.set_ylabel("tool speed per tick / full scale")
        ax.set_title(f"{name}: half-scale single-axis twists, 2 s each, one pose (commanded 0.5)")
        ax.legend(fontsize=8, loc="upper right")
    axes[1].set_xlabel("simulated time [s]")
    n = len(traces["rate"][0]) - 50
    freq = np.fft.rfftfreq(n, 0.01)
    for name, color in (("rate", "#d93025"), ("damped", "#1a73e8")):
        axes[2].semilogy(freq, np.mean(spectra[name], axis=0), color=color, label=name)
    axes[2].set_xlabel("frequency [Hz]")
    axes[2].set_ylabel("|FFT| of the along-axis speed, steady state")
    axes[2].set_title("spectrum: the rate controller rings at the heavy joints' oil-column modes (4-9 Hz)")
    axes[2].axvspan(4.0, 9.5, color="#fbbc04", alpha=0.2, label="oil-column modes of joints 1-4")
    axes[2].legend(fontsize=8)
    paths = [_save(fig, out / "tracking_ringing.png")]
    fig, ax = plt.subplots(figsize=(8, 3.5))
    names = list(diagnosis)
    ax.barh(names, [100 * diagnosis[k]["off_axis"] for k in names], color="#8ab4f8", edgecolor="#1a73e8")
    for i, k in enumerate(names):
        ax.text(100 * diagnosis[k]["off_axis"], i, f" {diagnosis[k]['off_axis']:.1%} (ripple "
                f"{diagnosis[k]['ripple']:.1%})", va="center", fontsize=8)
    ax.set_xlabel("per-tick off-axis / on-axis motion, settled [%]")
    ax.set_title("rate controller with one suspect removed")
    ax.invert_yaxis()
    paths.append(_save(fig, out / "tracking_cause.png"))
    return paths

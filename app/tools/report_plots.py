"""PNG plots of ``python main.py report`` (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # the Agg backend is chosen above, before pyplot loads
import numpy as np

from app.tools.session_row import SessionRow

AXES = ("x (roll)", "y (pitch)", "z (yaw)")


def _by_driver(sessions: list[SessionRow], key: str) -> dict[str, list[tuple[str, float]]]:
    groups: dict[str, list[tuple[str, float]]] = {}
    for s in sessions:
        value = s.row.get(key)
        groups.setdefault(str(s.row.get("driver") or "?"), [])
        if value is not None:
            groups[str(s.row.get("driver") or "?")].append((s.name, float(value)))
    return groups


def _bars(ax: plt.Axes, groups: dict[str, list[tuple[str, float]]], ylabel: str) -> None:
    for i, items in enumerate(groups.values()):
        values = [v for _, v in items]
        if values:
            ax.bar(i, float(np.mean(values)), color="#8ab4f8", edgecolor="#1a73e8")
            ax.scatter([i] * len(values), values, color="#174ea6", zorder=3)
            for name, v in items:
                ax.annotate(name, (i, v), textcoords="offset points", xytext=(6, 0), fontsize=7)
        else:
            ax.text(i, 0, "n/a", ha="center", va="bottom", color="gray")
    ax.set_xticks(range(len(groups)), list(groups))
    ax.set_ylabel(ylabel)
    ax.set_xlabel("interface (driver)")


def plot_by_interface(sessions: list[SessionRow], out: Path) -> list[str]:
    """Completion time and twist tracking per driver (mean bar, one dot per session); returns the file names."""
    names = []
    for key, ylabel, title, file in (
            ("completion_time_s", "completion time [s]", "Task completion time by interface (successful runs)",
             "completion_by_interface.png"),
            ("tracking_cosine", "mean cosine(commanded, achieved twist)", "Twist tracking by interface",
             "tracking_by_interface.png")):
        fig, ax = plt.subplots(figsize=(6, 4), dpi=110)
        _bars(ax, _by_driver(sessions, key), ylabel)
        ax.set_title(title)
        fig.tight_layout()
        fig.savefig(out / file)
        plt.close(fig)
        names.append(file)
    return names


def _integrated_rotation(times: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """Cumulative rotation [rad] (T, 3) from angular velocities [rad/s] (T, 3) (rectangle rule, held per tick)."""
    dt = np.diff(times, prepend=times[0])
    return np.cumsum(omega * dt[:, None], axis=0)


def _pose_rotation(quats: np.ndarray) -> np.ndarray:
    """Achieved rotation [rad] (T, 3): world-frame rotation vectors between successive xyzw tool quaternions
    (T, 4), summed, so it is comparable with the integrated command."""
    a, b = quats[1:], quats[:-1] * np.array([-1.0, -1.0, -1.0, 1.0])  # q_{k+1} * conj(q_k)
    ax, ay, az, aw = a.T
    bx, by, bz, bw = b.T
    rel = np.stack([aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
                    aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz], axis=-1)
    rel *= np.where(rel[:, 3:] < 0, -1.0, 1.0)  # shortest way round
    norm = np.linalg.norm(rel[:, :3], axis=1)
    scale = np.where(norm > 1e-12, 2 * np.arctan2(norm, rel[:, 3]) / np.maximum(norm, 1e-12), 2.0)
    return np.vstack([np.zeros((1, 3)), np.cumsum(rel[:, :3] * scale[:, None], axis=0)])


def plot_orientation(session: SessionRow, out: Path) -> str:
    """Commanded vs achieved angular velocity (top) and orientation (bottom) per axis; returns the file name."""
    tc, cmd = session.series["/telemetry/command/twist"]
    ta, ach = session.series["/telemetry/tool/twist"]
    fig, axes = plt.subplots(2, 3, figsize=(12, 6), dpi=110, sharex=True)
    have_pose = "/telemetry/tool/pose" in session.series
    for k in range(3):
        ax = axes[0, k]
        ax.plot(tc, cmd[:, 3 + k], label="commanded", color="#1a73e8")
        ax.plot(ta, ach[:, 3 + k], label="achieved", color="#e8710a", linestyle="--")
        ax.set_title(f"angular velocity about {AXES[k]}")
        ax.set_ylabel("[rad/s]")
        ax = axes[1, k]
        ax.plot(tc, _integrated_rotation(tc, cmd[:, 3:6])[:, k], label="commanded", color="#1a73e8")
        if have_pose:
            tp, pose = session.series["/telemetry/tool/pose"]
            ax.plot(tp, _pose_rotation(pose[:, 3:7])[:, k], label="achieved", color="#e8710a", linestyle="--")
        else:
            ax.plot(ta, _integrated_rotation(ta, ach[:, 3:6])[:, k], label="achieved", color="#e8710a",
                    linestyle="--")
        ax.set_title(f"orientation change about {AXES[k]}")
        ax.set_ylabel("[rad]")
        ax.set_xlabel("simulated time [s]")
    axes[0, 0].legend()
    row = session.row
    fig.suptitle(f"{session.name}: {row.get('driver')} / {row.get('resolver')} / {row.get('actuators')}")
    fig.tight_layout()
    name = f"orientation_{session.name}.png"
    fig.savefig(out / name)
    plt.close(fig)
    return name

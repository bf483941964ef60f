"""Master-arm calibration: encoder channel, sign, offset and scale per slave joint, captured and saved as JSON.

``target [rad] = zero_rad + sign * scale * wrap(counts - offset_counts) * 2 pi / 1024``, with ``wrap`` into
[-512, 512) counts. The offset is captured at start with the master arm held at the slave's start pose (its
``home``, the zero pose for the HMM arm), the seed's zeroing routine; sign and scale are edited by hand in the
file and kept when the offsets are recaptured (``--master-recalibrate``).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from app.core.errors import ConfigError, DriverError
from drivers.master_arm.protocol import COUNTS_PER_TURN, N_ENCODERS

HMM_JOINTS = ("shoulder_yaw", "shoulder_pitch", "upper_arm_roll", "elbow", "forearm_roll", "wrist_pitch", "wrist_yaw")
FILE_VERSION = 1
RAD_PER_COUNT = 2.0 * math.pi / COUNTS_PER_TURN


def wrap_counts(delta: np.ndarray) -> np.ndarray:
    """Angle differences [counts] wrapped into [-512, 512)."""
    half = COUNTS_PER_TURN / 2
    return (np.asarray(delta, dtype=float) + half) % COUNTS_PER_TURN - half


@dataclass(frozen=True)
class JointCalibration:
    """One slave joint: its encoder ``channel`` (None: not on the master arm, held at ``zero_rad``), ``sign``
    (+1 or -1), ``offset_counts`` [counts] read at the zero pose, ``scale`` (master -> slave angle ratio) and
    ``zero_rad`` [rad], the slave angle the master's zero pose stands for."""

    channel: int | None
    sign: int = 1
    offset_counts: float = 0.0
    scale: float = 1.0
    zero_rad: float = 0.0

    def __post_init__(self) -> None:
        channel = self.channel
        if channel is not None and (type(channel) is not int or not 0 <= channel < N_ENCODERS):
            raise ConfigError(f"channel must be null or an encoder index 0..{N_ENCODERS - 1}, got {self.channel!r}")
        if type(self.sign) is not int or self.sign not in (1, -1):
            raise ConfigError(f"sign must be 1 or -1, got {self.sign!r}")
        for name in ("offset_counts", "scale", "zero_rad"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ConfigError(f"{name} must be a finite number, got {value!r}")
        if not 0.0 < abs(self.scale) <= 10.0:
            raise ConfigError(f"scale must be non-zero with |scale| <= 10, got {self.scale!r}")
        if not abs(self.zero_rad) <= 2 * math.pi:
            raise ConfigError(f"zero_rad must be a slave joint angle within +-2 pi rad, got {self.zero_rad!r}")
        if not 0.0 <= self.offset_counts < COUNTS_PER_TURN:
            raise ConfigError(f"offset_counts must be in [0, {COUNTS_PER_TURN}) counts, got {self.offset_counts!r}")


def default_channels(joint_names: tuple[str, ...]) -> list[int | None]:
    """Encoder channel per joint: by HMM joint name when present, else by order for a 7-joint arm."""
    if any(name in HMM_JOINTS for name in joint_names):
        return [HMM_JOINTS.index(name) if name in HMM_JOINTS else None for name in joint_names]
    return [i if i < N_ENCODERS else None for i in range(len(joint_names))]


@dataclass(frozen=True)
class Calibration:
    """Per-joint calibration, in the order of the slave's joints."""

    joint_names: tuple[str, ...]
    joints: tuple[JointCalibration, ...]

    def __post_init__(self) -> None:
        channels = [j.channel for j in self.joints if j.channel is not None]
        shared = sorted({c for c in channels if channels.count(c) > 1})
        if shared:
            names = [n for n, j in zip(self.joint_names, self.joints, strict=True) if j.channel in shared]
            raise ConfigError(f"encoder channel(s) {shared} drive more than one joint ({', '.join(names)}); "
                              "give each joint its own channel or null")

    def targets(self, counts: np.ndarray) -> np.ndarray:
        """Slave joint targets [rad], shape (n,), from the latest valid counts per channel, shape (7,)."""
        channel = np.array([-1 if j.channel is None else j.channel for j in self.joints])  # (n,)
        gain = np.array([j.sign * j.scale * RAD_PER_COUNT for j in self.joints])  # (n,) [rad/count]
        offset = np.array([j.offset_counts for j in self.joints])  # (n,) [counts]
        zero = np.array([j.zero_rad for j in self.joints])  # (n,) [rad]
        delta = np.where(channel >= 0, wrap_counts(np.asarray(counts)[channel] - offset), 0.0)  # (n,) [counts]
        return zero + gain * delta

    def save(self, path: Path) -> None:
        """Write the calibration as JSON (``{"version": 1, "joints": {name: {...}}}``)."""
        joints = {n: asdict(j) for n, j in zip(self.joint_names, self.joints, strict=True)}
        doc = {"version": FILE_VERSION, "joints": joints}
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")

    @classmethod
    def load(cls, path: Path, joint_names: tuple[str, ...]) -> Calibration:
        """Read a calibration file for an arm with ``joint_names``; ConfigError says what is wrong and how to redo."""
        redo = f"fix {path} or pass --master-recalibrate to capture a new one"
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise ConfigError(f"cannot read master-arm calibration {path}: {exc}; {redo}") from exc
        if not isinstance(doc, dict) or doc.get("version") != FILE_VERSION or not isinstance(doc.get("joints"), dict):
            raise ConfigError(f"{path} is not a version-{FILE_VERSION} master-arm calibration; {redo}")
        if sorted(doc["joints"]) != sorted(joint_names):
            raise ConfigError(f"{path} calibrates joints {sorted(doc['joints'])}, "
                              f"this arm has {list(joint_names)}; {redo}")
        joints = []
        for name in joint_names:
            entry = doc["joints"][name]
            try:
                joints.append(JointCalibration(**entry))
            except (TypeError, ConfigError) as exc:
                raise ConfigError(f"{path}: joint {name}: {exc}; {redo}") from exc
        try:
            return cls(tuple(joint_names), tuple(joints))
        except ConfigError as exc:
            raise ConfigError(f"{path}: {exc}; {redo}") from exc


def capture(samples: np.ndarray, joint_names: tuple[str, ...], home: np.ndarray, max_spread_counts: float,
            template: Calibration | None = None) -> Calibration:
    """Zero the master arm from ``samples`` [counts], shape (m, 7), read while it is held at the slave's ``home``
    [rad], shape (n,). Raises DriverError naming every joint that moved more than ``max_spread_counts``."""
    base = samples[0]
    delta = wrap_counts(samples - base)  # (m, 7), unwrapped around the first sample
    spread = delta.max(axis=0) - delta.min(axis=0)  # (7,)
    channels = [j.channel for j in template.joints] if template else default_channels(joint_names)
    used = sorted({c for c in channels if c is not None})
    unsteady = [f"encoder {c} moved {spread[c]:.0f} counts ({math.degrees(spread[c] * RAD_PER_COUNT):.1f} deg)"
                for c in used if spread[c] > max_spread_counts]
    if unsteady:
        raise DriverError("master arm not steady during calibration: " + "; ".join(unsteady)
                          + f" (limit {max_spread_counts:g} counts). Hold it still at the slave's zero pose, restart")
    offsets = (base + delta.mean(axis=0)) % COUNTS_PER_TURN  # (7,)
    joints = []
    for i, channel in enumerate(channels):
        old = template.joints[i] if template else JointCalibration(channel)
        offset = 0.0 if channel is None else float(offsets[channel])
        joints.append(replace(old, offset_counts=round(offset, 3), zero_rad=float(home[i])))
    return Calibration(tuple(joint_names), tuple(joints))

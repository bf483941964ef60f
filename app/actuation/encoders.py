"""10-bit absolute joint encoders (the seed's joint-state service, F.1.3) and speed from their readings.

A reading is an integer tick in [0, 2^bits) per revolution with ``zero_tick`` (512) at the joint's zero:
tick = round(q / lsb + zero_tick + offset + noise) mod 2^bits, lsb = 2 pi / 2^bits [rad]. The noise is
Gaussian with ``jitter_lsb_std`` LSB, so readings flicker by 1-2 LSB (0.1-0.2 % of a revolution) as the
seed's AS5040 encoders did. :class:`EncoderReader` turns readings into an unwrapped angle (it follows a
joint through the 1023 -> 0 wrap) and a least-squares speed over a sliding window.
"""

from __future__ import annotations

import math

import numpy as np

from app.core.errors import ConfigError


class Encoders:
    """n absolute encoders with quantisation and LSB jitter.

    Args:
        n: number of joints.
        rng: the seeded generator for the jitter.
        bits: resolution (10: 1024 ticks per revolution).
        zero_tick: the reading at the joint's zero.
        jitter_lsb_std: standard deviation of the reading noise [LSB] (0: none).
        offset_ticks: per-joint calibration error [ticks] (n,) (None: perfectly calibrated).
    """

    def __init__(self, n: int, rng: np.random.Generator, bits: int = 10, zero_tick: int = 512,
                 jitter_lsb_std: float = 0.5, offset_ticks: np.ndarray | None = None) -> None:
        if not 2 <= bits <= 24:
            raise ConfigError(f"encoder bits must lie in [2, 24], got {bits!r}")
        self.counts = 2**bits
        if not 0 <= zero_tick < self.counts:
            raise ConfigError(f"encoder zero_tick must lie in [0, {self.counts - 1}], got {zero_tick!r}")
        if not jitter_lsb_std >= 0:
            raise ConfigError(f"encoder jitter_lsb_std must be >= 0 [LSB], got {jitter_lsb_std!r}")
        self.n, self.rng, self.zero_tick, self.jitter = n, rng, zero_tick, float(jitter_lsb_std)
        self.lsb_rad = 2.0 * math.pi / self.counts
        self.offset = np.zeros(n) if offset_ticks is None else np.asarray(offset_ticks, dtype=float)
        if self.offset.shape != (n,):
            raise ConfigError(f"encoder offset_ticks needs one value per joint ({n}), got shape {self.offset.shape}")

    def read(self, q: np.ndarray) -> np.ndarray:
        """Ticks (n,) int64 in [0, counts) for joint angles ``q`` [rad] (n,)."""
        raw = q / self.lsb_rad + (self.zero_tick + self.offset)
        if self.jitter > 0:
            raw = raw + self.rng.normal(0.0, self.jitter, self.n)
        return np.rint(raw).astype(np.int64) % self.counts

    def decode(self, ticks: np.ndarray) -> np.ndarray:
        """Angles [rad] (n,) in [-pi, pi) of readings ``ticks`` (n,)."""
        half = self.counts // 2
        return ((np.asarray(ticks) - self.zero_tick + half) % self.counts - half) * self.lsb_rad

    def tick_delta(self, new: np.ndarray, old: np.ndarray) -> np.ndarray:
        """Signed shortest tick change (n,) from ``old`` to ``new`` readings (handles 1023 -> 0)."""
        half = self.counts // 2
        return (np.asarray(new) - old + half) % self.counts - half


class EncoderReader:
    """Unwrapped angle [rad] and least-squares speed [rad/s] from successive readings at a fixed period.

    Args:
        encoders: the encoders read.
        sample_dt_s: period between readings [s].
        window_s: speed window [s]; at least two readings (then the speed is the seed's difference quotient).
    """

    def __init__(self, encoders: Encoders, sample_dt_s: float, window_s: float = 0.05) -> None:
        if not sample_dt_s > 0 or not window_s > 0:
            raise ConfigError(f"encoder sample period and velocity window must be > 0 s, got {sample_dt_s}, {window_s}")
        self.enc = encoders
        self.m = max(2, round(window_s / sample_dt_s))  # readings in the window
        k = np.arange(self.m) - (self.m - 1) / 2.0
        self.weights = k / (sample_dt_s * float(k @ k))  # (m,) slope of a line fit, oldest first
        self.ticks = np.zeros(encoders.n, dtype=np.int64)
        self.angle = np.zeros(encoders.n)
        self.speed = np.zeros(encoders.n)
        self._buf = np.zeros((2 * self.m, encoders.n))
        self._i = 0

    def reset(self, ticks: np.ndarray) -> None:
        """Start from absolute readings ``ticks`` (n,) at rest."""
        self.ticks = np.asarray(ticks, dtype=np.int64)
        self.angle = self.enc.decode(self.ticks)
        self.speed = np.zeros(self.enc.n)
        self._buf[:] = self.angle
        self._i = 0

    def update(self, ticks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Take the next readings (n,); return the unwrapped angle [rad] (n,) and speed [rad/s] (n,)."""
        self.angle = self.angle + self.enc.tick_delta(ticks, self.ticks) * self.enc.lsb_rad
        self.ticks = ticks
        i, m = self._i, self.m
        self._buf[i] = self._buf[i + m] = self.angle  # two copies: the window is always one contiguous slice
        self._i = (i + 1) % m
        self.speed = self.weights @ self._buf[i + 1:i + 1 + m]
        return self.angle, self.speed

"""The emulated microcontroller's side of the downlink: deframe, check, keep the newest frame, describe it.

What real firmware does with :mod:`drivers.master_arm.downlink` frames, minus the PWM: every block between two
0x00 bytes is decoded; a frame that fails (COBS, length, CRC, version, range) is counted and ignored; a frame
older than ``timeout_s`` counts as none, so the force commands fall to zero as the firmware's would.
"""

from __future__ import annotations

import threading
import time
from collections import Counter

import numpy as np

from drivers.master_arm.downlink import (
    DOWNLINK_MAX_ENCODED,
    FLAG_BITS,
    FORCE_FULL_SCALE,
    DownlinkFrame,
    decode_downlink,
)
from drivers.master_arm.protocol import N_ENCODERS, Deframer, FrameError

LED_NAMES = {"off": "dark", "on": "green", "actuated": "orange", "fault": "red"}
MANIPULATOR_NAMES = {"off": "dark", "on": "blue", "active": "amber", "error": "red"}


class DownlinkMonitor:
    """Receives downlink bytes (from any thread) and answers what the device shows and feels now.

    Args:
        timeout_s: a frame older than this [s] no longer drives the motors (the firmware's watchdog).
    """

    def __init__(self, timeout_s: float = 0.1) -> None:
        self.timeout_s = timeout_s
        self.counts = Counter[str]()
        self._unread: list[DownlinkFrame] = []  # valid frames not yet taken (the newest 1000)
        self._deframer = Deframer(DOWNLINK_MAX_ENCODED)
        self._latest: DownlinkFrame | None = None
        self._latest_t = -np.inf
        self._lock = threading.Lock()

    def feed(self, data: bytes, t_s: float | None = None) -> list[DownlinkFrame]:
        """Add received bytes (monotonic time ``t_s`` [s]); returns the valid frames they completed."""
        t_s = time.monotonic() if t_s is None else t_s
        frames = []
        for block in self._deframer.feed(data):
            try:
                frames.append(decode_downlink(block))
            except FrameError as exc:
                self.counts[f"bad_{exc.kind}"] += 1
        with self._lock:
            if frames:
                self.counts["frames_ok"] += len(frames)
                self._latest, self._latest_t = frames[-1], t_s
                self._unread = (self._unread + frames)[-1000:]
        return frames

    def take(self) -> list[DownlinkFrame]:
        """The valid frames received since the last call, oldest first."""
        with self._lock:
            frames, self._unread = self._unread, []
        return frames

    @property
    def latest(self) -> DownlinkFrame | None:
        """The newest valid frame (however old)."""
        with self._lock:
            return self._latest

    def fractions(self, t_s: float | None = None) -> np.ndarray:
        """Force commands per channel as fractions of the maximum torque, (7,); zero when force feedback is off
        or the newest frame is older than ``timeout_s``."""
        t_s = time.monotonic() if t_s is None else t_s
        with self._lock:
            frame, age = self._latest, t_s - self._latest_t
        if frame is None or age > self.timeout_s or not frame.flag("force_feedback"):
            return np.zeros(N_ENCODERS)
        return np.asarray(frame.forces, dtype=float) / FORCE_FULL_SCALE


def describe(frame: DownlinkFrame) -> str:
    """One line for the emulator's terminal: both lights, the flags and the force per channel."""
    r, g, b = frame.rgb
    flags = [name for name in FLAG_BITS if frame.flag(name)]
    forces = " ".join(f"{c}:{f / FORCE_FULL_SCALE:+.2f}" for c, f in enumerate(frame.forces))
    return (f"LED {LED_NAMES[frame.interface_light]} ({frame.interface_light}, #{r:02x}{g:02x}{b:02x}), "
            f"arm {MANIPULATOR_NAMES[frame.manipulator_light]} ({frame.manipulator_light}); "
            f"flags {','.join(flags) or '-'}; severity {frame.severity / 255:.2f}; force {forces}")

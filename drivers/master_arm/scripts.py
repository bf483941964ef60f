"""Scripted and keyboard joint motions for the master-arm emulator: (t [s], hold_s [s]) -> (angles [rad], buttons)."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from drivers.master_arm.protocol import BUTTON_ACTUATE, BUTTON_TOOL, N_ENCODERS

Pose = tuple[np.ndarray, int]  # joint angles [rad] (7,), button bits
WAVE_AMPLITUDE_RAD = np.array([0.4, 0.3, 0.3, 0.35, 0.4, 0.3, 0.4])  # (7,)
WAVE_PERIOD_S = np.array([4.0, 5.0, 6.0, 4.5, 3.5, 5.5, 3.0])  # (7,)


def wave(t_s: float, hold_s: float) -> Pose:
    """Still at zero with the dead-man released for ``hold_s`` [s] (calibration), then every joint waves."""
    if t_s < hold_s:
        return np.zeros(N_ENCODERS), 0
    tau = t_s - hold_s
    ramp = min(1.0, tau / 1.0)  # amplitude ramps in over 1 s so the slave is not asked to jump
    angles = ramp * WAVE_AMPLITUDE_RAD * np.sin(2 * math.pi * tau / WAVE_PERIOD_S)
    return angles, BUTTON_ACTUATE | (BUTTON_TOOL if math.sin(2 * math.pi * tau / 8.0) > 0.5 else 0)


def hold(t_s: float, hold_s: float) -> Pose:
    """Still at zero; the dead-man is pressed after ``hold_s`` [s]."""
    return np.zeros(N_ENCODERS), BUTTON_ACTUATE if t_s >= hold_s else 0


def unsteady(t_s: float, hold_s: float) -> Pose:
    """An operator who never holds still (5 deg tremor on joint 1): calibration must refuse it."""
    angles = np.zeros(N_ENCODERS)
    angles[1] = math.radians(5.0) * math.sin(2 * math.pi * 3.0 * t_s)
    return angles, 0


SCRIPTS: dict[str, Callable[[float, float], Pose]] = {"wave": wave, "hold": hold, "unsteady": unsteady}


KEYS_HELP = "keys: 1-7 select a joint, + / - move it, 0 zero pose, space dead-man on/off, t tool on/off, q quit"


class KeyboardArm:
    """Keyboard-driven master arm (see :data:`KEYS_HELP`); each + / - moves the selected joint by ``step_rad``.

    ``resistance`` (optional) returns the downlink's force commands per channel as fractions in [-1, 1]
    (:meth:`drivers.master_arm.monitor.DownlinkMonitor.fractions`): a key press against a force moves the joint
    by ``step_rad * (1 - |force|)``, so a saturated wall stops the joint as a real motor would hold the hand.
    """

    def __init__(self, step_rad: float = math.radians(2.0),
                 resistance: Callable[[], np.ndarray] | None = None) -> None:
        self.step_rad = step_rad
        self.resistance = resistance
        self.angles = np.zeros(N_ENCODERS)  # (7,) [rad]
        self.joint = 0
        self.buttons = 0
        self.quit = False

    def _step(self, direction: float) -> float:
        """The joint's move [rad] for one key press in ``direction`` (+1 or -1), less what the force resists."""
        force = 0.0 if self.resistance is None else float(self.resistance()[self.joint])
        against = max(0.0, min(1.0, -direction * force)) if math.isfinite(force) else 0.0
        return direction * self.step_rad * (1.0 - against)

    def key(self, char: str) -> None:
        """Apply one key press (anything but a single known character is ignored)."""
        if len(char) != 1:
            return
        if char in "1234567":
            self.joint = int(char) - 1
        elif char in "+=-_":
            self.angles[self.joint] += self._step(1.0 if char in "+=" else -1.0)
        elif char == "0":
            self.angles[:] = 0.0
        elif char == " ":
            self.buttons ^= BUTTON_ACTUATE
        elif char == "t":
            self.buttons ^= BUTTON_TOOL
        elif char == "q":
            self.quit = True

    def __call__(self, t_s: float, hold_s: float) -> Pose:
        return self.angles.copy(), self.buttons

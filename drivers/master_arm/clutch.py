"""The master arm's clutch: holding it lets the operator re-position the master without moving the slave.

The clutch is bit 2 of the frame's buttons byte (:data:`BUTTON_CLUTCH`; bits 0 and 1 are the actuation and tool
buttons, :mod:`drivers.master_arm.protocol`). While it is held the driver keeps commanding the slave targets it
sent last (the slave settles there and stays) and the gripper holds. On release the master-to-slave offset is
re-anchored, ``offset = frozen - calibrated``, so the first target after re-engaging equals the frozen one and
later targets follow the master's motion from there: no joint jumps by more than the master moved since
(the clutch test: at most one encoder count across a re-engage). The offset stays until the next clutch.
"""

from __future__ import annotations

import numpy as np

BUTTON_CLUTCH = 0x04  # buttons byte bit 2: the clutch


class Clutch:
    """Master-to-slave offset with a clutch (module docstring).

    Args:
        lower, upper: the slave's joint limits [rad] (n,); targets stay within them.
    """

    def __init__(self, lower: np.ndarray, upper: np.ndarray) -> None:
        self.lower, self.upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        self.offset = np.zeros(self.lower.shape)  # [rad] (n,) added to the calibrated targets
        self.frozen: np.ndarray | None = None  # the targets [rad] (n,) held while clutched
        self.last: np.ndarray | None = None
        self.engagements = 0  # clutch presses

    @property
    def held(self) -> bool:
        """The clutch is held (the slave is frozen)."""
        return self.frozen is not None

    def targets(self, calibrated: np.ndarray, buttons: int) -> np.ndarray:
        """The slave targets [rad] (n,) for the calibrated master angles ``calibrated`` [rad] (n,) and the frame's
        ``buttons`` byte."""
        calibrated = np.asarray(calibrated, dtype=float)
        if buttons & BUTTON_CLUTCH:
            if self.frozen is None:
                self.engagements += 1
                self.frozen = self.last if self.last is not None else self._follow(calibrated)
            return self.frozen.copy()
        if self.frozen is not None:  # re-engage: the slave continues from where it was frozen
            self.offset = self.frozen - calibrated
            self.frozen = None
        self.last = self._follow(calibrated)
        return self.last.copy()

    def _follow(self, calibrated: np.ndarray) -> np.ndarray:
        return np.clip(calibrated + self.offset, self.lower, self.upper)

"""One session as the comparison report sees it (``python main.py report``): its row and its time series."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass
class SessionRow:
    """One compared session: its table row and, from a recording, its time series (T rows each)."""

    name: str
    row: dict[str, Any] = field(default_factory=dict)
    series: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)  # path -> (times [s], values)

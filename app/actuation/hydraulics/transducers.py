"""Pressure transducers at the actuator ports: load pressure P_L as a controller can read it.

Each actuator has one transducer on each port (A and B), as hydraulic manipulators do for active damping and
load sensing. For the symmetric valve and actuator of the models the port pressures are
P_A = (P_s + P_L) / 2 and P_B = (P_s - P_L) / 2 (Merritt 1967, 2.5); each reading is the port pressure plus
Gaussian noise, clipped to the transducer's range and rounded to its resolution (the ADC step), and the
controller's P_L is the difference of the two readings.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from app.core.errors import ConfigError


@dataclass(frozen=True)
class TransducerSpec:
    """One transducer type (the ``[pressure_transducers]`` table).

    Attributes:
        range_pa: full scale [Pa]; readings are clipped to [0, range_pa].
        noise_std_pa: standard deviation of one reading's noise [Pa].
        resolution_pa: reading step [Pa] (0: continuous).
    """

    range_pa: float = 4.0e7
    noise_std_pa: float = 2.0e4
    resolution_pa: float = 1.0e4

    def __post_init__(self) -> None:
        for name in ("range_pa", "noise_std_pa", "resolution_pa"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise ConfigError(f"[pressure_transducers] {name} must be a finite number >= 0 [Pa], got {value!r}")
        if not self.range_pa > 0:
            raise ConfigError(f"[pressure_transducers] range_pa must be > 0 [Pa], got {self.range_pa!r}")

    @classmethod
    def from_table(cls, table: dict[str, Any]) -> TransducerSpec:
        """Validate a ``[pressure_transducers]`` table."""
        valid = ("range_pa", "noise_std_pa", "resolution_pa")
        unknown = sorted(set(table) - set(valid))
        if unknown:
            raise ConfigError(f"[pressure_transducers] has unknown keys {unknown}; valid keys: {', '.join(valid)}")
        return cls(**table)

    @property
    def load_pressure_variance(self) -> float:
        """Variance [Pa^2] of the P_L reading (two ports: noise plus the rounding error of each)."""
        return 2.0 * (self.noise_std_pa**2 + self.resolution_pa**2 / 12.0)


class PressureTransducers:
    """Port transducers on k actuators.

    Args:
        spec: the transducer type.
        rng: seeded generator of the reading noise.
    """

    def __init__(self, spec: TransducerSpec, rng: np.random.Generator) -> None:
        self.spec, self.rng = spec, rng

    def _reading(self, pressure: np.ndarray) -> np.ndarray:
        spec = self.spec
        raw = pressure + self.rng.normal(0.0, spec.noise_std_pa, pressure.shape) if spec.noise_std_pa else pressure
        raw = np.minimum(np.maximum(raw, 0.0), spec.range_pa)
        if spec.resolution_pa > 0:
            raw = np.rint(raw / spec.resolution_pa) * spec.resolution_pa
        return raw

    def read(self, load_pressure: np.ndarray, supply_pa: np.ndarray) -> np.ndarray:
        """Measured P_L [Pa] (k,) for true load pressures ``load_pressure`` (k,) at supply ``supply_pa`` (k,)."""
        ports = np.empty((2, np.shape(load_pressure)[0]))  # both ports in one reading: the noise of A, then B
        np.add(supply_pa, load_pressure, out=ports[0])
        np.subtract(supply_pa, load_pressure, out=ports[1])
        ports *= 0.5
        port_a, port_b = self._reading(ports)
        return port_a - port_b

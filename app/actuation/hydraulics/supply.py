"""One pump for every valve: the supply node's pressure, and flow sharing when the valves ask for more.

The pump is pressure-compensated: it delivers up to ``pump_max_flow_m3ps`` while the supply pressure P_s is
below its setting ``pressure_pa`` and destrokes to the demand at the setting. Between pump and valves sit the
supply line (oil volume ``line_volume_m3``) and an optional gas accumulator (``accumulator_volume_m3`` of gas
at ``accumulator_precharge_pa``, polytropic exponent 1.4). Per physics step the supply pressure follows
C(P_s) dP_s/dt = Q_pump - sum_i |Q_L,i(P_s)|, integrated implicitly (Newton on the step): when the valves
together ask for more than the pump gives, P_s sags and the valves nearest their load pressure lose flow
first, so an arm without flow sharing bends its tool path.

:func:`share` is the controller-side answer (load-independent flow sharing, the LUDV idea): scale every
joint's speed demand by one factor so the flow they need fits the pump; the joints keep their ratios and
the tool its direction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from app.core.errors import ConfigError

POLYTROPIC = 1.4  # [-] accumulator gas, adiabatic (fast discharges)
NEWTON_STEPS = 4


@dataclass(frozen=True)
class SupplySpec:
    """The ``[supply]`` table's pump and accumulator (SI units; see defaults.toml for the sources).

    Attributes:
        pressure_pa: compensator setting, the nominal P_s [Pa].
        pump_max_flow_m3ps: largest pump flow [m^3/s].
        line_volume_m3: oil between pump and valves [m^3].
        accumulator_volume_m3: gas volume at precharge [m^3] (0: no accumulator).
        accumulator_precharge_pa: gas precharge pressure [Pa].
        bulk_modulus_pa: the oil's effective bulk modulus [Pa].
        share_margin: fraction of the pump flow the flow sharing hands out (the rest feeds the feedback) [-].
    """

    pressure_pa: float
    pump_max_flow_m3ps: float
    line_volume_m3: float
    accumulator_volume_m3: float
    accumulator_precharge_pa: float
    bulk_modulus_pa: float
    share_margin: float

    @classmethod
    def from_config(cls, config: dict[str, Any]) -> SupplySpec:
        """The spec of a loaded hydraulics config."""
        table = config["supply"]
        keys = ("pump_max_flow_m3ps", "line_volume_m3", "accumulator_volume_m3", "accumulator_precharge_pa",
                "share_margin")
        values = {}
        for key in keys:
            value = table.get(key)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise ConfigError(f"[supply] {key} must be a finite number >= 0, got {value!r} "
                                  "(see app/actuation/hydraulics/defaults.toml)")
            values[key] = float(value)
        if not values["pump_max_flow_m3ps"] > 0 or not values["line_volume_m3"] > 0:
            raise ConfigError("[supply] pump_max_flow_m3ps and line_volume_m3 must be > 0")
        if not 0 < values["share_margin"] <= 1:
            raise ConfigError(f"[supply] share_margin must lie in (0, 1], got {values['share_margin']}")
        if values["accumulator_volume_m3"] > 0 and not 0 < values["accumulator_precharge_pa"] < table["pressure_pa"]:
            raise ConfigError("[supply] accumulator_precharge_pa must lie in (0, pressure_pa) with an accumulator")
        return cls(pressure_pa=float(table["pressure_pa"]), bulk_modulus_pa=float(config["fluid"]["bulk_modulus_pa"]),
                   **values)


class Supply:
    """The supply node of k valves (see module docstring).

    Args:
        spec: pump, line and accumulator.
        flow_gain: each valve's no-load full-spool flow at the nominal P_s [m^3/s] (k,).
    """

    def __init__(self, spec: SupplySpec, flow_gain: np.ndarray) -> None:
        self.spec, self.flow_gain = spec, np.asarray(flow_gain, dtype=float)
        self._flow_gain = self.flow_gain.tolist()
        self.pressure = spec.pressure_pa  # P_s [Pa]
        self.demand = 0.0  # sum of the valves' supply flows [m^3/s]
        self.pump_flow = 0.0  # delivered [m^3/s]

    def reset(self) -> None:
        """Full pressure, nothing flowing."""
        self.pressure, self.demand, self.pump_flow = self.spec.pressure_pa, 0.0, 0.0

    def _capacitance(self, p: float) -> float:
        spec = self.spec
        c = spec.line_volume_m3 / spec.bulk_modulus_pa
        if spec.accumulator_volume_m3 > 0 and p > spec.accumulator_precharge_pa:
            gas = spec.accumulator_volume_m3 * (spec.accumulator_precharge_pa / p) ** (1.0 / POLYTROPIC)
            c += gas / (POLYTROPIC * p)
        return c

    def _demand(self, p: float, spool: list[float], load: list[float],
                slope: bool = True) -> tuple[float, float]:
        """Sum of |Q_L| [m^3/s] at supply pressure p [Pa] and its derivative d/dp (0.0 when ``slope`` is
        False: the common step at the setting needs only the sum). Plain floats: eight valves cost less
        element by element than as numpy calls."""
        nominal = self.spec.pressure_pa
        total = d_dp = 0.0
        for gain, x, load_pa in zip(self._flow_gain, spool, load, strict=True):
            if x == 0.0:  # a closed valve passes no flow, and adds nothing to the slope
                continue
            drop = p - load_pa if x > 0.0 else p + load_pa  # the metering edge: P_s - sign(x_v) P_L
            root = math.sqrt((drop if drop > 0.0 else 0.0) / nominal)
            flow = gain * abs(x)
            total += flow * root
            if slope:
                d_dp += 0.5 * flow / ((root if root > 1e-3 else 1e-3) * nominal)
        return total, d_dp

    def step(self, spool: list[float], load_pa: list[float], dt_s: float) -> float:
        """Advance by ``dt_s`` [s] with the valves at ``spool`` (k,) against load pressures ``load_pa`` (k,) [Pa]
        (sequences of floats); returns the new supply pressure [Pa]."""
        spec, p0 = self.spec, self.pressure
        if p0 >= spec.pressure_pa:  # at the setting: stays there unless the valves want more than the pump gives
            self.demand = self._demand(p0, spool, load_pa, slope=False)[0]
            if self.demand <= spec.pump_max_flow_m3ps:
                self.pump_flow = self.demand
                return p0
        c = self._capacitance(p0) / dt_s
        p = p0
        for _ in range(NEWTON_STEPS):
            demand, slope = self._demand(p, spool, load_pa)
            p = p - (c * (p - p0) + demand - spec.pump_max_flow_m3ps) / (c + slope)
            p = min(max(p, 0.0), spec.pressure_pa)
        self.pressure = p
        self.demand = self._demand(p, spool, load_pa, slope=False)[0]
        self.pump_flow = spec.pump_max_flow_m3ps if p < spec.pressure_pa else min(self.demand,
                                                                                  spec.pump_max_flow_m3ps)
        return p


def share(flows: np.ndarray, available_m3ps: float) -> float:
    """Flow-sharing factor in (0, 1]: 1 when the flows (k,) [m^3/s] fit ``available_m3ps``, else their ratio."""
    total = float(np.abs(flows).sum())
    return 1.0 if total <= available_m3ps else available_m3ps / total

"""The seed's three valve-actuator models (Appendix A), vectorised over k actuators.

Every model maps the normalised spool x_v / x_v,max in [-1, 1] (k,) and the actuator speed (k,)
[m/s or rad/s] to the actuator force (k,) [N or N m]; the mechanics (PyBullet or a test rig) integrate
motion. Call order per step is semi-implicit: advance the mechanics with the last force, then call
``step`` with the *new* speed. ``advance`` is the same step on plain Python floats: on the arm's eight
valves, float arithmetic element by element costs a fraction of the numpy calls' fixed overhead (the
arm's per-step path). "Actuator" coordinates are piston stroke [m] or motor angle [rad]; "area" is the
piston area [m^2] or the motor displacement [m^3/rad].

- simple (A.1): flow proportional to spool, pressure constant: the actuator speed is imposed
  (``kinematic``), whatever the load.
- pressure (A.2): load pressure proportional to spool, P_L = P_s x_v; no flow limit.
- full (A.3, Merritt 1967): Q_L = Cd w x_v sqrt((P_s - sign(x_v) P_L) / rho),
  Q_L = A v + C_t P_L + V_t / (4 beta) dP_L/dt, force A P_L; ideal port relief valves keep
  |P_L| <= the relief pressure (they vent whatever flow that takes).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from app.actuation.hydraulics.params import DriveSpec
from app.core.registry import Registry

SQRT_SMOOTHING = 1e-3  # [-] width of the region around (P_s - sign P_L) / P_s = 0 where the root is made linear


@dataclass(frozen=True)
class ActuatorArrays:
    """Per-actuator constants, each shape (k,).

    Attributes:
        area: piston area [m^2] or motor displacement [m^3/rad].
        volume: V_t [m^3]; flow_gain: no-load full-spool flow [m^3/s]; leakage: C_t [m^3/(s Pa)].
        supply: P_s [Pa]; relief: relief cracking pressure [Pa] (inf: none); stiffness: 4 beta / V_t [Pa/m^3].
    """

    area: np.ndarray
    volume: np.ndarray
    flow_gain: np.ndarray
    leakage: np.ndarray
    supply: np.ndarray
    relief: np.ndarray
    stiffness: np.ndarray

    @classmethod
    def from_specs(cls, specs: Sequence[DriveSpec]) -> ActuatorArrays:
        """Stack the constants of ``specs`` in order."""
        volume = np.array([s.total_volume_m3 for s in specs])
        return cls(area=np.array([s.displacement for s in specs]), volume=volume,
                   flow_gain=np.array([s.flow_gain_m3ps for s in specs]),
                   leakage=np.array([s.leakage_m3_per_s_pa for s in specs]),
                   supply=np.array([s.supply_pressure_pa for s in specs]),
                   relief=np.array([s.relief_pressure_pa for s in specs]),
                   stiffness=np.array([4.0 * s.bulk_modulus_pa for s in specs]) / volume)


def smooth_sqrt(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """sign(u) sqrt(|u|), made linear for |u| << SQRT_SMOOTHING, and the factor (u^2 + s^2)^(-1/4).

    Half that factor is the root's slope for |u| >> s (and half the slope at u = 0), which is all the
    linearly implicit update needs: it scales the step, never the fixed point.
    """
    scale = (u * u + SQRT_SMOOTHING**2) ** -0.25
    return u * scale, scale


class HydraulicModel(ABC):
    """Base class of the valve-actuator models.

    ``set_spool`` takes the spools (k,) in [-1, 1] whenever the valves move (each control sample);
    ``step`` then advances one mechanics step. ``pressure`` P_L [Pa] and ``flow`` Q_L [m^3/s] are (k,).
    """

    name: str = ""
    kinematic: bool = False  # True: the model imposes the actuator speed (see imposed_speed)
    supply_dependent: bool = False  # True: the valve flows follow the supply pressure (set_supply)

    def __init__(self, arrays: ActuatorArrays) -> None:
        self.c = arrays
        self.pressure = np.zeros(arrays.area.shape)
        self.spool = np.zeros(arrays.area.shape)
        self.supply_frac = 1.0  # present supply pressure / the nominal P_s [-]
        self._inv_nominal = float(np.mean(1.0 / arrays.supply)) if arrays.supply.size else 0.0

    def set_supply(self, pressure_pa: float) -> None:
        """The supply pressure [Pa] at the valves for the next steps (the nominal P_s until called)."""
        self.supply_frac = pressure_pa * self._inv_nominal

    def reset(self, pressure_pa: np.ndarray) -> None:
        """Closed valves and load pressures ``pressure_pa`` [Pa] (k,), e.g. those holding the load at rest."""
        self.pressure = np.array(pressure_pa, dtype=float)
        self.set_spool(np.zeros_like(self.pressure))

    def set_spool(self, spool: np.ndarray) -> None:
        """Move the valves to ``spool`` (k,) (normalised: -1 and 1 full travel, 0 closed)."""
        self.spool = spool

    @property
    def flow(self) -> np.ndarray:
        """Load flow Q_L [m^3/s] (k,) through the valves."""
        return self.c.flow_gain * self.spool

    def step(self, speed: np.ndarray, dt_s: float) -> np.ndarray:
        """Advance by ``dt_s`` [s] at the new actuator speeds (k,); return the actuator forces (k,)."""
        return np.array(self.advance(np.asarray(speed, dtype=float).tolist(), dt_s))

    @abstractmethod
    def advance(self, speed: list[float], dt_s: float) -> list[float]:
        """``step`` on plain floats: actuator speeds (k,) -> actuator forces (k,); ``pressure`` stays an array."""

    @abstractmethod
    def spool_for(self, speed: np.ndarray, load_pressure: np.ndarray) -> np.ndarray:
        """Spool (k,) (unclipped) that gives actuator ``speed`` (k,) against ``load_pressure`` (k,) [Pa]."""

    def imposed_speed(self) -> np.ndarray:
        """Actuator speeds (k,) a kinematic model imposes at the present spools; force models have none."""
        raise NotImplementedError(f"the {self.name} model computes forces, not speeds")


class SimpleModel(HydraulicModel):
    """A.1: Q = k_v x_v = A v; the pressure is the supply pressure, whatever the load (never overloads)."""

    name = "simple"
    kinematic = True

    def set_spool(self, spool: np.ndarray) -> None:
        self.spool = spool
        self.pressure = self.c.supply * np.sign(spool)

    def advance(self, speed: list[float], dt_s: float) -> list[float]:
        return (self.c.area * self.pressure).tolist()

    def imposed_speed(self) -> np.ndarray:
        return self.c.flow_gain * self.spool / self.c.area

    def spool_for(self, speed: np.ndarray, load_pressure: np.ndarray) -> np.ndarray:
        return self.c.area * speed / self.c.flow_gain


class PressureModel(HydraulicModel):
    """A.2: P_L = P_s x_v (the seed's counter-example): force without any flow limit."""

    name = "pressure"

    def set_spool(self, spool: np.ndarray) -> None:
        self.spool = spool
        self.pressure = self.c.supply * spool
        self._force = self.c.area * self.pressure

    def advance(self, speed: list[float], dt_s: float) -> list[float]:
        self._speed = speed
        return self._force.tolist()

    @property
    def flow(self) -> np.ndarray:
        """The flow the actuator displaces, A v [m^3/s] (k,) (the model has no valve flow)."""
        return self.c.area * np.asarray(getattr(self, "_speed", np.zeros_like(self.spool)), dtype=float)

    def spool_for(self, speed: np.ndarray, load_pressure: np.ndarray) -> np.ndarray:
        return load_pressure / self.c.supply  # the model has no speed relation: it can only balance the load


class FullModel(HydraulicModel):
    """A.3: state P_L per actuator (x_p, v_p live in the mechanics), linearly implicit in P_L.

    P_L' = 4 beta / V_t (Q_L(x_v, P_L) - A v - C_t P_L), advanced as P += dt f / (1 - dt df/dP):
    stable for the stiff oil column with the valve closed at any step; then |P_L| <= relief.
    """

    name = "full"
    supply_dependent = True

    def __init__(self, arrays: ActuatorArrays) -> None:
        super().__init__(arrays)
        self._inv_supply = 1.0 / arrays.supply
        self._relief = list(zip((-arrays.relief).tolist(), arrays.relief.tolist(), strict=True))  # (low, high)
        self._area = arrays.area.tolist()
        self._root = [1.0] * arrays.area.size
        self._constants(1e-3)

    def _constants(self, dt_s: float) -> None:
        """Per-step gains for step ``dt_s`` [s] (recomputed only when the step changes)."""
        c = self.c
        self._area_dt = (dt_s * c.stiffness * c.area).tolist()  # [Pa per m/s] or [Pa per rad/s]
        self._valve_dt = dt_s * c.stiffness * c.flow_gain  # [Pa] per step at full spool, no load
        leak_p = dt_s * c.stiffness * c.leakage  # [-]
        self._leak = list(zip(leak_p.tolist(), (1.0 + leak_p).tolist(), strict=True))  # (C_t term, 1 + C_t term) [-]
        self._dt_s = dt_s
        self.set_spool(self.spool)

    def set_spool(self, spool: np.ndarray) -> None:
        self.spool = spool
        side = np.sign(spool) * self._inv_supply  # which metering edge opens, per Pa of P_L
        flow_dt = self._valve_dt * spool  # [Pa] per step at no load
        slope_dt = 0.5 * np.abs(flow_dt) * self._inv_supply  # [-], times the root factor
        # one tuple of step constants per actuator, rebuilt when the valves move (each control sample)
        self._edges = list(zip(side.tolist(), flow_dt.tolist(), slope_dt.tolist(), self._area_dt, self._leak,
                               self._relief, strict=True))

    def advance(self, speed: list[float], dt_s: float) -> list[float]:
        if dt_s != self._dt_s:
            self._constants(dt_s)
        frac, smoothing = self.supply_frac, SQRT_SMOOTHING**2
        pressures, roots = [], []
        for (side, flow_dt, slope_dt, area_dt, (leak_p, leak_dt), (low, high)), p, v in zip(
                self._edges, self.pressure.tolist(), speed, strict=True):
            u = frac - side * p
            scale = (u * u + smoothing) ** -0.25  # smooth_sqrt, element by element
            root = u * scale
            p = p + (flow_dt * root - area_dt * v - leak_p * p) / (slope_dt * scale + leak_dt)
            pressures.append(low if p < low else high if p > high else p)
            roots.append(root)
        self.pressure = np.array(pressures)
        self._root = roots
        return [a * p for a, p in zip(self._area, pressures, strict=True)]

    @property
    def flow(self) -> np.ndarray:
        return self.c.flow_gain * self.spool * np.array(self._root)

    def spool_for(self, speed: np.ndarray, load_pressure: np.ndarray) -> np.ndarray:
        c = self.c
        flow = c.area * speed + c.leakage * load_pressure
        headroom = np.maximum(self.supply_frac - np.sign(flow) * load_pressure * self._inv_supply, 1e-6)
        return flow / (c.flow_gain * np.sqrt(headroom))


MODELS: Registry[type[HydraulicModel]] = Registry("hydraulic model")
for _model in (SimpleModel, PressureModel, FullModel):
    MODELS.register(_model.name, _model)

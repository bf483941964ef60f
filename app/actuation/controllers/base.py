"""The joint-controller contract: measured joints and a reference -> valve spools, once per control sample.

Controllers are vectorised over n joints. Most compute a joint speed demand [rad/s] and turn it into
spool with ``to_spool``, the plant inversion the actuator supplies (it uses the valve's flow equation
at the joint's RNEA load, so the same gains suit every joint); bang-bang drives the spool directly.
Spools are normalised: -1 and 1 are full spool travel, 0 is closed (valve signal 0.5).

Software deadband (Appendix B.4.6, the seed's fix for chatter), with hysteresis: a joint whose reference is
at rest and whose position error falls below ``deadband_rad`` is held (its valve gets the zero-speed spool,
which only makes up the leakage at the joint's load) until the error exceeds ``RELEASE_FACTOR`` times the
deadband. Without the hysteresis, readings that flicker by an encoder count across the band make every
position controller hunt.

Controllers that set ``uses_observer`` get the actuator's state estimate (:class:`StateEstimate`) and the
per-joint oil-column terms (:class:`PlantTerms`) in their input; their hold test uses the estimated angle.
"""

from __future__ import annotations

import inspect
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from app.core.errors import ConfigError

RELEASE_FACTOR = 2.0  # [-] a held joint is released once its error exceeds this multiple of the deadband


@dataclass(frozen=True)
class StateEstimate:
    """The observer's joint state (n,) each: angle [rad], speed [rad/s], load pressure P_L [Pa]."""

    q: np.ndarray
    qd: np.ndarray
    pressure_pa: np.ndarray


@dataclass(frozen=True)
class PlantTerms:
    """Each joint's linearised oil column at the present pose (n,) each, for gain scheduling.

    Attributes:
        oil_radps: natural frequency of the joint on its oil column, sqrt((j A)^2 / (J C_h)) [rad/s].
        friction_per_s: viscous friction over inertia, b (M^-1)_ii [1/s].
        capacitance: hydraulic capacitance C_h = V_t / (4 beta) [m^3/Pa].
        flow_gain: the valve's no-load flow at full spool [m^3/s].
        model_pressure_pa: the load pressure P_L the arm's model expects (RNEA load and friction) [Pa].
        valve_lag_s: the valve's first-order time constant [s].
    """

    oil_radps: np.ndarray
    friction_per_s: np.ndarray
    capacitance: np.ndarray
    flow_gain: np.ndarray
    model_pressure_pa: np.ndarray
    valve_lag_s: np.ndarray


@dataclass(frozen=True)
class ControlInput:
    """One control sample.

    Attributes:
        q: measured joint positions [rad] (n,) (encoders in the loop, never the simulator's angle).
        qd: estimated joint speeds [rad/s] (n,) (from the same readings).
        q_ref, qd_ref: reference positions [rad] and speeds [rad/s] (n,).
        dt_s: sampling period [s].
        to_spool: joint speed demand (n,) [rad/s] -> unclipped spool (n,).
        spool_sign: +1 where a positive spool moves the joint positive, else -1 (n,).
        estimate: the observer's state (controllers with ``uses_observer``; None elsewhere).
        plant: the oil-column terms (with ``estimate``; None elsewhere).
    """

    q: np.ndarray
    qd: np.ndarray
    q_ref: np.ndarray
    qd_ref: np.ndarray
    dt_s: float
    to_spool: Callable[[np.ndarray], np.ndarray]
    spool_sign: np.ndarray
    estimate: StateEstimate | None = None
    plant: PlantTerms | None = None


class JointController(ABC):
    """Base class of the joint controllers (registered by ``--controller`` name).

    Args:
        n: number of joints.
        deadband_rad: position error [rad] under which a joint at rest gets a closed valve (0: none).
    """

    name: str = ""
    position_reference: bool = True  # follows absolute joint targets when the command has them
    uses_reference: bool = True  # reads q_ref (the open-loop rate controller does not)
    uses_observer: bool = False  # needs ControlInput.estimate and .plant

    def __init__(self, n: int, deadband_rad: float = 0.0) -> None:
        if not (isinstance(deadband_rad, (int, float)) and 0 <= deadband_rad < np.inf):
            raise ConfigError(f"{self.name}: deadband_rad must be a finite number >= 0 [rad], got {deadband_rad!r}")
        self.n = n
        self.deadband_rad = float(deadband_rad)
        self.held = np.zeros(n, dtype=bool)  # joints inside their deadband (see module docstring)

    def reset(self) -> None:
        """Forget any internal state (integrators, filters, the held joints)."""
        self.held = np.zeros(self.n, dtype=bool)

    def update(self, inp: ControlInput) -> np.ndarray:
        """Spools (n,) in [-1, 1] for this sample."""
        spool = np.minimum(np.maximum(self.drive(inp), -1.0), 1.0)
        if self.deadband_rad > 0:
            q = inp.estimate.q if self.uses_observer and inp.estimate is not None else inp.q
            error = np.abs(inp.q_ref - q)
            band = np.where(self.held, RELEASE_FACTOR * self.deadband_rad, self.deadband_rad)
            self.held = (error < band) & (inp.qd_ref == 0.0)
            if self.held.any():
                hold = np.minimum(np.maximum(self.hold_spool(inp), -1.0), 1.0)
                spool = np.where(self.held, hold, spool)
        return spool

    def hold_spool(self, inp: ControlInput) -> np.ndarray:
        """Unclipped spools (n,) of held joints: zero speed at the joint's load (after ``drive`` this sample)."""
        return inp.to_spool(np.zeros(self.n))

    @abstractmethod
    def drive(self, inp: ControlInput) -> np.ndarray:
        """Unclipped spools (n,) for this sample."""


def _keywords(cls: type[JointController]) -> list[str]:
    keys: list[str] = []
    for klass in cls.__mro__:
        if issubclass(klass, JointController) and "__init__" in vars(klass):
            keys += [p for p in inspect.signature(klass.__init__).parameters if p not in ("self", "n", "kwargs")]
    return sorted(set(keys))


def build_controller(cls: type[JointController], n: int, table: dict[str, Any]) -> JointController:
    """``cls`` for n joints with the gains of its ``[controllers.NAME]`` config table."""
    valid = _keywords(cls)
    unknown = sorted(set(table) - set(valid))
    if unknown:
        raise ConfigError(f"[controllers.{cls.name}] has unknown keys {unknown}; valid keys: {', '.join(valid)}")
    return cls(n, **table)

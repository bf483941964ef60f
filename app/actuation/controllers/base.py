"""The joint-controller contract: measured joints and a reference -> valve spools, once per control sample.

Controllers are vectorised over n joints. Most compute a joint speed demand [rad/s] and turn it into
spool with ``to_spool``, the plant inversion the actuator supplies (it uses the valve's flow equation
at the joint's RNEA load, so the same gains suit every joint); bang-bang drives the spool directly.
Spools are normalised: -1 and 1 are full spool travel, 0 is closed (valve signal 0.5).

Software deadband (Appendix B.4.6, the seed's fix for chatter): a joint whose reference is at rest and
whose position error is below ``deadband_rad`` gets a closed valve.
"""

from __future__ import annotations

import inspect
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from app.core.errors import ConfigError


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
    """

    q: np.ndarray
    qd: np.ndarray
    q_ref: np.ndarray
    qd_ref: np.ndarray
    dt_s: float
    to_spool: Callable[[np.ndarray], np.ndarray]
    spool_sign: np.ndarray


class JointController(ABC):
    """Base class of the joint controllers (registered by ``--controller`` name).

    Args:
        n: number of joints.
        deadband_rad: position error [rad] under which a joint at rest gets a closed valve (0: none).
    """

    name: str = ""
    position_reference: bool = True  # follows absolute joint targets when the command has them
    uses_reference: bool = True  # reads q_ref (the open-loop rate controller does not)

    def __init__(self, n: int, deadband_rad: float = 0.0) -> None:
        if not deadband_rad >= 0:
            raise ConfigError(f"{self.name}: deadband_rad must be >= 0 [rad], got {deadband_rad!r}")
        self.n = n
        self.deadband_rad = float(deadband_rad)

    def reset(self) -> None:  # noqa: B027 - stateless controllers keep nothing
        """Forget any internal state (integrators, last sample)."""

    def update(self, inp: ControlInput) -> np.ndarray:
        """Spools (n,) in [-1, 1] for this sample."""
        spool = np.minimum(np.maximum(self.drive(inp), -1.0), 1.0)
        if self.deadband_rad > 0:
            hold = (np.abs(inp.q_ref - inp.q) < self.deadband_rad) & (inp.qd_ref == 0.0)
            spool = np.where(hold, 0.0, spool)
        return spool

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

"""The Actuator contract: how joint commands become efforts in the physics world.

The loop calls ``command(cmd)`` once per control tick and ``before_step(sim)`` before every physics
step. An actuator reads the simulator's joint state only as its physical input (e.g. the joint speed
that drives a hydraulic flow equation); controllers see encoders, not the simulator.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # annotations only: the actuator registry is imported for --help
    from app.robot.physics import Sim


@dataclass(frozen=True)
class JointCommand:
    """One control tick's request to the actuators.

    Attributes:
        qd: joint velocity references [rad/s], shape (n,), already through the safety layer.
        q_target: joint position targets [rad], shape (n,), for position-mode drivers, else None.
        gripper: finger speed request in [-1, 1] (positive opens, 0 holds).
    """

    qd: np.ndarray
    q_target: np.ndarray | None = None
    gripper: float = 0.0


class Actuator(ABC):
    """Base class of actuator backends (registered by ``--actuators`` name)."""

    name: str = ""

    @abstractmethod
    def attach(self, sim: Sim) -> None:
        """Bind to the simulator's arm (set motor modes)."""

    @abstractmethod
    def command(self, cmd: JointCommand) -> None:
        """Take this control tick's command."""

    @abstractmethod
    def before_step(self, sim: Sim) -> None:
        """Apply efforts for the next physics step."""

    def telemetry(self) -> dict[str, np.ndarray]:
        """Per-tick values to record under ``/telemetry/<key>`` (key -> 1-D array); empty by default."""
        return {}

    def drain_events(self) -> list[tuple[str, str]]:
        """Events since the last call as (kind, message), e.g. ("overload", "..."); empty by default."""
        return []

    def measured_q(self) -> np.ndarray | None:
        """Chain joint angles [rad] (n,) as the backend's sensors report them (encoders), which the resolver
        sees; None (the default): the backend has no sensors of its own and the resolver sees the simulator's."""
        return None

    def valves(self) -> np.ndarray | None:
        """Valve signals (k,) in [0, 1], 0.5 closed (the seed's convention), for the manipulator light; None
        (the default): the backend has no valves and a joint drive counts as open while it moves."""
        return None


@dataclass
class GripperDrive:
    """The gripper's single actuator: both fingers at one speed [m/s] with a force limit [N]."""

    speed_mps: float = 0.1
    force_n: float = 2000.0
    request: float = field(default=0.0)

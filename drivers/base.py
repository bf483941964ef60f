"""The Driver contract: how an operator interface plugs into the loop.

A driver turns one input device (or a script) into :class:`~app.core.command.OperatorCommand` values.
Contract, checked for every registered driver by ``tests/test_driver_conformance.py``:

1. ``connect()`` opens the device and raises :class:`~app.core.errors.DriverError` with a clear message if it
   cannot; ``disconnect()`` releases it and may be called twice. Nothing is opened in ``__init__``.
2. ``poll(now_s, obs)`` never blocks (well under 1 ms): it returns the newest command, or ``None`` when it
   has nothing new. ``now_s`` is the loop's clock [s]; the command's ``timestamp_s`` is the time the input
   it carries was read, on that clock. Input older than ``stale_after_s`` must yield no motion.
3. ``health`` reports :class:`Health` (state and a message) for the status lights.
4. A driver module never imports pybullet and never touches the simulator: it sees only the
   :class:`~app.core.observation.Observation` it is handed (what an operator would see).
5. Optional: ``raw_state() -> dict[str, float]``, the device inputs as read, recorded under
   ``/input/<driver>/<name>``; ``counters() -> dict[str, int]``, validation counters merged into the metrics.

Plugins register a :class:`DriverPlugin` in ``drivers/__init__.py``'s ``DRIVER_MODULES`` by name. The module
holding ``PLUGIN`` stays light (it is imported for ``--help`` and flag parsing): it declares the driver's settings
class (``config_class``, whose fields are its flags; :mod:`app.core.settings`) and a factory that imports the
driver itself.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, replace
from enum import StrEnum

import numpy as np

from app.core.command import OperatorCommand
from app.core.observation import Observation, Waypoint
from app.core.settings import resolve_config


class HealthState(StrEnum):
    """Driver health as the interface light shows it."""

    DISCONNECTED = "disconnected"
    OK = "ok"
    STALE = "stale"
    FAULT = "fault"


@dataclass(frozen=True)
class Health:
    """A driver's health state and a human-readable reason."""

    state: HealthState
    message: str = ""


@dataclass(frozen=True)
class DriverContext:
    """What a driver may know about the session: the arm's joints and the world's scripted plan.

    Attributes:
        joint_names: chain joint names, length n.
        lower, upper: joint limits [rad], shape (n,).
        home: home pose [rad], shape (n,).
        waypoints: the world's plan for the scripted operator (may be empty).
        config: the driver's settings (an instance of its plugin's ``config_class``; None: the defaults).
    """

    joint_names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    home: np.ndarray
    waypoints: tuple[Waypoint, ...] = ()
    config: object | None = None


class Driver(ABC):
    """Base class of every operator-interface driver (see the module docstring for the contract)."""

    name: str = ""
    stale_after_s: float = 0.25

    @abstractmethod
    def connect(self) -> None:
        """Open the device; raise DriverError with what to check if it cannot be opened."""

    @abstractmethod
    def disconnect(self) -> None:
        """Release the device; safe to call more than once."""

    @abstractmethod
    def poll(self, now_s: float, obs: Observation | None) -> OperatorCommand | None:
        """Return the newest command (non-blocking) or None when there is nothing new."""

    @property
    @abstractmethod
    def health(self) -> Health:
        """Current health for the status lights."""

    def __enter__(self) -> Driver:
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        self.disconnect()


@dataclass(frozen=True)
class DriverPlugin:
    """A registered driver.

    Attributes:
        name, summary: the ``--driver`` name and a one-line description.
        create: factory; its context's ``config`` is already an instance of ``config_class`` (see :meth:`make`).
        config_class: the driver's frozen settings dataclass (its fields declare the flags), or None.
        emulator: ``"module:function"`` of a device emulator, ``main(argv) -> int``, run by
            ``python main.py emulate NAME`` (the driver's name with dashes), or None.
    """

    name: str
    summary: str
    create: Callable[[DriverContext], Driver]
    config_class: type | None = None
    emulator: str | None = None

    def make(self, ctx: DriverContext) -> Driver:
        """The driver for ``ctx``, whose ``config`` may be None (the defaults); ConfigError for a foreign one."""
        return self.create(replace(ctx, config=resolve_config("driver", self.name, self.config_class, ctx.config)))

"""The Driver contract: how an operator interface plugs into the loop.

A driver turns one input device (or a script) into :class:`~app.core.command.OperatorCommand` values.
Contract, checked by :func:`drivers.conformance.check_driver` (run over every registered driver by
``tests/test_driver_conformance.py``; run it on your own driver too):

1. ``connect()`` opens the device and raises :class:`~app.core.errors.DriverError` with a clear message if it
   cannot; ``disconnect()`` releases it and may be called twice. Nothing is opened in ``__init__``.
2. ``poll(now_s, obs)`` never blocks (well under 1 ms): it returns the newest command, or ``None`` when it
   has nothing new. ``now_s`` is the loop's clock [s]; the command's ``timestamp_s`` is the time the input
   it carries was read, on that clock. Input older than ``stale_after_s`` must yield no motion.
3. ``health`` reports :class:`Health` (state and a message) for the status lights.
4. A driver module never imports pybullet and never touches the simulator: it sees only the
   :class:`~app.core.observation.Observation` it is handed (what an operator would see).
5. Optional abilities have defaults here; override what the device has:

   - ``finished`` (False): a scripted or replayed operator is done, and the session ends;
   - ``live`` (False): input from a person in real time (its watchdogs count wall-clock time), so the loop is
     paced to the wall clock, headless or not;
   - ``estopped`` (False): the device's e-stop is latched (the status lights show it);
   - ``raw_state() -> dict[str, float]`` ({}): the device inputs as read, recorded under ``/input/<driver>/<name>``;
   - ``counters() -> dict[str, int]`` ({}): validation counters, merged into the metrics;
   - ``send_feedback(feedback)`` (nothing): the loop's :class:`~app.core.feedback.Feedback` after every tick
     (lights, limiter severity, contact, ...) for the device to show (rumble, LEDs); never blocks;
   - ``feedback_state() -> dict[str, float]`` ({}): what the driver last sent down to the device (LED colour,
     rumble, force commands), recorded under ``/feedback/<driver>/<name>`` so a reviewer sees what the operator felt;
   - ``console_keys`` (()) and ``on_console_keys(pressed)`` (nothing): pygame key names the driver wants from
     the operator console, and the callback the console calls every tick with the subset held now (for
     interfaces that send no buttons of their own);
   - :class:`ConsoleAttachable`: a driver that draws its own help or status implements
     ``attach_surface(surface)`` and draws into the console's strip instead of a window of its own.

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
from typing import Protocol, runtime_checkable

import numpy as np

from app.core.command import OperatorCommand
from app.core.feedback import Feedback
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
    """Base class of every operator-interface driver (see the module docstring for the contract).

    Attributes:
        name: the registered name; stale_after_s: age [s] after which its input must yield no motion.
        finished: the driver has nothing more to send (the session ends); estopped: its e-stop is latched.
        console_keys: pygame key names the driver wants from the operator console (see ``on_console_keys``).
        live: the input comes from a person on a device in real time, with wall-clock watchdogs (gamepad,
            phone, master arm, ...): the loop then runs paced to the wall clock even headless, so that
            simulated time never outruns them. False (the default): a script or a replay, which may run as
            fast as the machine can.
    """

    name: str = ""
    stale_after_s: float = 0.25
    finished: bool = False
    estopped: bool = False
    console_keys: tuple[str, ...] = ()
    live: bool = False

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

    def raw_state(self) -> dict[str, float]:
        """The device's inputs as last read (name -> value), recorded under ``/input/<driver>/<name>``."""
        return {}

    def counters(self) -> dict[str, int]:
        """Validation counters (name -> count), merged into the metrics as ``driver_counters``."""
        return {}

    def send_feedback(self, feedback: Feedback) -> None:  # noqa: B027 - optional ability, nothing by default
        """Show the loop's per-tick feedback on the device (rumble, LEDs, force); must not block."""

    def feedback_state(self) -> dict[str, float]:
        """What the driver last sent down to its device (name -> value), recorded under ``/feedback/<driver>/``."""
        return {}

    def on_console_keys(self, pressed: frozenset[str]) -> None:  # noqa: B027 - optional ability
        """The operator console's keys of ``console_keys`` held now (called every tick while a console runs)."""

    def __enter__(self) -> Driver:
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        self.disconnect()


@runtime_checkable
class ConsoleAttachable(Protocol):
    """A driver that draws its help or status into a strip of the operator console instead of its own window."""

    def attach_surface(self, surface: object) -> None:
        """Draw into ``surface`` (a pygame Surface) from now on."""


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

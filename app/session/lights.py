"""Status lights as explicit state machines (seed section 4.5.3.1, Tables 2 and 3).

Interface light (Table 2): ``on`` green = interface active, output not published; ``actuated`` orange =
active and publishing (dead-man held, the loop acting on its commands). Two states the seed's table
implies but does not list: ``off`` (dark, driver disconnected) and ``fault`` (red: e-stop latched, driver
fault, its watchdog tripped (stale input), or the driver raised this tick).

Manipulator light (Table 3): ``error`` red = joint state evaluated, errors found; ``on`` blue = joint state
evaluated, valves inactive; ``active`` amber = joints and valves active; ``off`` (dark) before the first
evaluation. Errors: a joint angle outside its limits by more than ``limit_tolerance_rad`` or non-finite,
the non-finite safety limiter, an e-stop, or an actuator fault event (``overload``) within ``fault_hold_s``.

Both machines latch their fault state: they leave it only once the condition has cleared *and* the
output is at rest (dead-man released / valves closed), so a fault is never hidden by motion.

The loop owns :class:`StatusLights` (a stage after sensing): it fills the lights into the driver's
:class:`~app.core.feedback.Feedback` every tick and records them; the operator console only shows them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum
from typing import ClassVar

import numpy as np

from app.control.safety import SafetyResult
from app.core.command import Gripper, OperatorCommand
from app.core.errors import ConfigError
from app.core.feedback import LightState
from app.core.observation import Observation
from app.session.context import Event
from app.session.telemetry import TelemetrySink
from drivers.base import Health, HealthState

FAULT_EVENT_KINDS = frozenset({"overload"})  # actuator events that make the manipulator light red
VALVE_DEADBAND = 0.01  # |valve signal - 0.5| below this counts as closed (seed F.1.3 convention: 0.5 closed)
MOTION_EPS_RADPS = 1e-6  # [rad/s] joint velocity command below which an ideal actuator's "valve" is closed


class Light(StrEnum):
    """Every light state of both machines (names as recorded)."""

    OFF = "off"
    ON = "on"
    ACTUATED = "actuated"
    FAULT = "fault"
    ACTIVE = "active"
    ERROR = "error"


COLOURS: dict[Light, tuple[str, tuple[int, int, int]]] = {  # state -> (colour name, RGB)
    Light.OFF: ("dark", (60, 60, 60)),
    Light.ON: ("green", (0, 200, 60)),
    Light.ACTUATED: ("orange", (255, 140, 0)),
    Light.FAULT: ("red", (230, 30, 30)),
    Light.ACTIVE: ("amber", (255, 191, 0)),
    Light.ERROR: ("red", (230, 30, 30)),
}
MANIPULATOR_COLOURS = {**COLOURS, Light.ON: ("blue", (40, 110, 255))}
INTERFACE_STATES = (Light.OFF, Light.ON, Light.ACTUATED, Light.FAULT)  # recorded index = position here
MANIPULATOR_STATES = (Light.OFF, Light.ON, Light.ACTIVE, Light.ERROR)


@dataclass(frozen=True)
class LightInputs:
    """One tick's inputs to both machines.

    Attributes:
        health: the driver's health state.
        estop: the driver reports a latched e-stop.
        driver_error: the driver raised during this tick's poll.
        publishing: the loop acted on an enabled command (dead-man held, input fresh).
        joint_error: a human-readable joint-state error ("" when the joint state is fine).
        valves_active: any valve (or, for ideal actuators, any joint drive) is open.
    """

    health: HealthState
    estop: bool = False
    driver_error: bool = False
    publishing: bool = False
    joint_error: str = ""
    valves_active: bool = False


class StateMachine:
    """A table-driven machine: ``TABLE[(state, event)] -> next state``; every pair must be listed."""

    TABLE: ClassVar[dict[tuple[Light, str], Light]] = {}
    INITIAL = Light.OFF

    def __init__(self) -> None:
        self.state = self.INITIAL

    def event(self, inputs: LightInputs) -> str:
        raise NotImplementedError

    def step(self, inputs: LightInputs) -> bool:
        """Advance one tick; returns True when the state changed."""
        nxt = self.TABLE[(self.state, self.event(inputs))]
        changed, self.state = nxt is not self.state, nxt
        return changed


class InterfaceLightMachine(StateMachine):
    """Table 2 plus off/fault. Events by priority: disconnect > fault > actuate > idle."""

    TABLE: ClassVar[dict[tuple[Light, str], Light]] = {
        **{(s, "disconnect"): Light.OFF for s in INTERFACE_STATES},
        **{(s, "fault"): Light.FAULT for s in INTERFACE_STATES},
        (Light.OFF, "idle"): Light.ON, (Light.OFF, "actuate"): Light.ACTUATED,
        (Light.ON, "idle"): Light.ON, (Light.ON, "actuate"): Light.ACTUATED,
        (Light.ACTUATED, "idle"): Light.ON, (Light.ACTUATED, "actuate"): Light.ACTUATED,
        (Light.FAULT, "idle"): Light.ON, (Light.FAULT, "actuate"): Light.FAULT,  # release the dead-man to clear
    }

    def event(self, inputs: LightInputs) -> str:
        if inputs.health is HealthState.DISCONNECTED:
            return "disconnect"
        if inputs.estop or inputs.driver_error or inputs.health in (HealthState.FAULT, HealthState.STALE):
            return "fault"
        return "actuate" if inputs.publishing else "idle"


class ManipulatorLightMachine(StateMachine):
    """Table 3 plus off. Events by priority: error > active > rest."""

    TABLE: ClassVar[dict[tuple[Light, str], Light]] = {
        **{(s, "error"): Light.ERROR for s in MANIPULATOR_STATES},
        (Light.OFF, "rest"): Light.ON, (Light.OFF, "active"): Light.ACTIVE,
        (Light.ON, "rest"): Light.ON, (Light.ON, "active"): Light.ACTIVE,
        (Light.ACTIVE, "rest"): Light.ON, (Light.ACTIVE, "active"): Light.ACTIVE,
        (Light.ERROR, "rest"): Light.ON, (Light.ERROR, "active"): Light.ERROR,  # clears once the valves close
    }

    def event(self, inputs: LightInputs) -> str:
        if inputs.joint_error or inputs.estop:
            return "error"
        return "active" if inputs.valves_active else "rest"


@dataclass(frozen=True)
class LightsConfig:
    """Light thresholds: how far [rad] a joint may pass its limit before it is an error, and how long [s] an
    actuator fault event keeps the manipulator light red."""

    limit_tolerance_rad: float = 0.02
    fault_hold_s: float = 1.0

    def __post_init__(self) -> None:
        for name in ("limit_tolerance_rad", "fault_hold_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ConfigError(f"lights: {name} must be a finite number >= 0, got {value!r}")


class StatusLights:
    """Both machines, fed once per tick by the loop, and their recording (see README "Status lights").

    Args:
        config: thresholds; joint_names, lower, upper: the arm's chain and its limits [rad] (n,);
        dt_s: control tick [s] (time spent per state); opening_m: the gripper opening [m] at the start.
    """

    def __init__(self, config: LightsConfig, joint_names: Sequence[str], lower: np.ndarray, upper: np.ndarray,
                 dt_s: float, opening_m: float) -> None:
        self.config = config
        self.joint_names, self.lower, self.upper, self.dt_s = tuple(joint_names), lower, upper, dt_s
        self.interface, self.manipulator = InterfaceLightMachine(), ManipulatorLightMachine()
        self._machines = (("interface", self.interface, COLOURS),
                          ("manipulator", self.manipulator, MANIPULATOR_COLOURS))
        self.reason = {"interface": "", "manipulator": ""}
        self.time_in: dict[str, dict[str, float]] = {"interface": {}, "manipulator": {}}
        self.transitions = 0
        self._last_fault_s = -np.inf
        self._fault_text = ""
        self._last_opening = opening_m
        self._low, self._high = lower - config.limit_tolerance_rad, upper + config.limit_tolerance_rad
        self._shown = {name: self._light(name) for name in ("interface", "manipulator")}

    def declare(self, sink: TelemetrySink) -> None:
        """Tell the recording what the light indices mean: named states in their colours."""
        for name, states, colours in (("interface", INTERFACE_STATES, COLOURS),
                                      ("manipulator", MANIPULATOR_STATES, MANIPULATOR_COLOURS)):
            sink.state_series(f"/telemetry/lights/{name}", [f"{s.value} ({colours[s][0]})" for s in states],
                              [colours[s][1] for s in states])

    def inputs(self, time_s: float, health: Health, estop: bool, driver_error: bool, command: OperatorCommand,
               safety: SafetyResult, obs: Observation, events: Sequence[Event],
               valves: np.ndarray | None) -> LightInputs:
        """This tick's light inputs: the driver's health, e-stop and whether it raised; the command acted on,
        the safety result, the observation, the events since the last tick and the valve signals (None:
        an actuator without valves, whose joint drives count as valves)."""
        for ev in events:
            if ev.kind in FAULT_EVENT_KINDS:
                self._last_fault_s, self._fault_text = time_s, f"{ev.kind}: {ev.text}"
        ok = (obs.q >= self._low) & (obs.q <= self._high)  # False for NaN too
        error = ""
        if not ok.all():
            if not (np.isfinite(obs.q).all() and np.isfinite(obs.qd).all()):
                error = "non-finite joint state"
            else:
                error = "outside limits: " + ", ".join(self.joint_names[i] for i in np.flatnonzero(~ok))
        elif safety.limiter == "nonfinite":
            error = "resolver gave a non-finite joint velocity"
        elif time_s - self._last_fault_s <= self.config.fault_hold_s:
            error = self._fault_text
        if estop and not error:
            error = "e-stop"
        return LightInputs(health=health.state, estop=estop, driver_error=driver_error, publishing=command.enable,
                           joint_error=error, valves_active=self._valves_active(command, safety, obs, valves))

    def _valves_active(self, command: OperatorCommand, safety: SafetyResult, obs: Observation,
                       valves: np.ndarray | None) -> bool:
        if valves is not None:
            return bool((np.abs(np.asarray(valves) - 0.5) > VALVE_DEADBAND).any())
        opening = obs.gripper_opening_m
        gripper_moving = command.gripper is not Gripper.HOLD and abs(opening - self._last_opening) > 1e-7
        self._last_opening = opening
        return bool((np.abs(safety.qd) > MOTION_EPS_RADPS).any()) or gripper_moving

    def update(self, time_s: float, health: Health, inputs: LightInputs, sink: TelemetrySink) -> None:
        """Advance both machines one tick on ``inputs``; log each change on ``/telemetry/lights/<light>`` and
        the state indices in the tick's row."""
        for name, machine, colours in self._machines:
            if machine.step(inputs):
                self.transitions += 1
                colour, rgb = colours[machine.state]
                reason = (health.message or health.state.value) if name == "interface" else inputs.joint_error
                self.reason[name] = reason
                text = f"{machine.state.value} ({colour})" + (f": {reason}" if reason else "")
                sink.text(f"/telemetry/lights/{name}", time_s, text, rgb)
                self._shown[name] = self._light(name)
            spent = self.time_in[name]
            spent[machine.state.value] = spent.get(machine.state.value, 0.0) + self.dt_s
        sink.scalars({
            "/telemetry/lights/interface": np.array([float(INTERFACE_STATES.index(self.interface.state))]),
            "/telemetry/lights/manipulator": np.array([float(MANIPULATOR_STATES.index(self.manipulator.state))])})

    def colour(self, which: str) -> tuple[str, tuple[int, int, int]]:
        """(colour name, RGB) of the ``interface`` or ``manipulator`` light now."""
        if which == "interface":
            return COLOURS[self.interface.state]
        return MANIPULATOR_COLOURS[self.manipulator.state]

    def state(self, which: str) -> LightState:
        """The ``interface`` or ``manipulator`` light now, as the driver and the console get it."""
        return self._shown[which]

    def _light(self, which: str) -> LightState:
        machine = self.interface if which == "interface" else self.manipulator
        colour, rgb = self.colour(which)
        return LightState(machine.state.value, colour, rgb, self.reason[which])

    @property
    def fault(self) -> bool:
        """Either light shows a fault (interface) or an error (manipulator)."""
        return self.interface.state is Light.FAULT or self.manipulator.state is Light.ERROR

    def metrics(self) -> dict[str, object]:
        return {"lights": {"interface_s": dict(self.time_in["interface"]),
                           "manipulator_s": dict(self.time_in["manipulator"]), "transitions": self.transitions,
                           "final": {"interface": self.interface.state.value,
                                     "manipulator": self.manipulator.state.value}}}

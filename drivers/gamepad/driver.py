"""The gamepad driver: a standard game controller as the seed's Joystick Interface, with what its operators
asked for (section 4.7.3-4.7.4): live speed control, a toggle gripper, task-space <-> joint jog, feedback at
the limits (rumble), plus a latched e-stop and hot-plug. Pads with an LED (DualShock 4, DualSense, ...) show
the interface light's colour (Table 2: green on, orange actuated, red fault).

Safety rules: nothing moves unless the dead-man is held **and** was pressed while this pad was connected,
calibrated and not e-stopped; unplugging stops all motion at the next poll; the e-stop latches until reset,
and after a reset (or a replug, or a recalibration) motion resumes only on a fresh dead-man press.
"""

from __future__ import annotations

from app.core.command import Frame, Gripper, Mode, OperatorCommand
from app.core.errors import ConfigError
from app.core.feedback import Feedback
from app.core.observation import Observation
from drivers.base import Driver, Health, HealthState
from drivers.gamepad.device import PadDevice, PadEvent
from drivers.gamepad.mapping import TASK_AXES, TRIGGERS, Binding, Mapping
from drivers.gamepad.signal import ZeroCalibration

RUMBLE_MS = 250  # each rumble request runs this long [ms]; it is renewed while the cause lasts
RUMBLE_RENEW_S = 0.1  # renew period [s] on the loop clock


class GamepadDriver(Driver):
    """Task-space and joint jogging from an SDL game controller through a :class:`Mapping`."""

    name = "gamepad"
    live = True  # a person in real time: the loop is paced to the wall clock

    def __init__(self, mapping: Mapping, joint_names: tuple[str, ...]) -> None:
        if not joint_names:
            raise ConfigError("the gamepad driver needs the arm's joint names (for joint jog); got none")
        self.mapping = mapping
        self.joint_names = joint_names
        self.device = PadDevice()
        self.calibration = ZeroCalibration(mapping.bands.rest_limit)
        self._connected = False
        self._reset_state()

    def _reset_state(self) -> None:
        m = self.mapping
        self.mode, self.frame, self.gripper = Mode.TWIST, Frame.BASE, Gripper.HOLD
        self.speed_scale = m.speed_start
        self.joint = 0
        self.layer = "main"
        self.estopped = False
        self._on_plug()

    def _on_plug(self) -> None:
        """A pad came or went: disarm and forget its zeros and buttons (the e-stop latch and settings stay)."""
        self.armed = False  # a dead-man press began on this pad while calibrated and not e-stopped
        self.message = ""
        self.calibration.offsets = {}
        self._prev: dict[str, bool] = {}
        self._raw: dict[str, float] = {}
        self._rumble = (0.0, 0.0, -1.0)  # low, high, loop time [s] of the last request
        self._led: tuple[int, int, int] | None = None  # the colour the pad's LED was last set to

    # -- Driver contract --------------------------------------------------------------------------------
    def connect(self) -> None:
        self.device.open()
        self._connected = True
        self._reset_state()

    def disconnect(self) -> None:
        if self._connected:
            self.device.rumble(0.0, 0.0, 0)
            self.device.close()
        self._connected = False

    @property
    def health(self) -> Health:
        if not self._connected:
            return Health(HealthState.DISCONNECTED, "not connected")
        if not self.device.present:
            extra = f" (ignored, no SDL mapping: {', '.join(self.device.ignored)})" if self.device.ignored else ""
            return Health(HealthState.DISCONNECTED, "no gamepad: plug in any pad SDL knows" + extra)
        if self.estopped:
            return Health(HealthState.FAULT, f"e-stop latched: press {self.mapping.buttons['estop_reset']} to reset")
        if not self.calibration.calibrated:
            return Health(HealthState.FAULT, self.message)
        where = f"joint {self.joint_names[self.joint]}" if self.mode is Mode.JOINT_JOG else f"frame {self.frame.value}"
        return Health(HealthState.OK, f"{self.device.name}: {self.mode.value}, {where}, speed {self.speed_scale:.2f}"
                      + (f"; {self.message}" if self.message else ""))

    def raw_state(self) -> dict[str, float]:
        """The pad's inputs as last read (names -> values; sticks [-1, 1], triggers [0, 1], buttons 0/1) and
        ``connected`` (1 or 0), for recording under ``/input/gamepad/*``."""
        return {**self._raw, "connected": float(self.device.present)}

    def poll(self, now_s: float, obs: Observation | None) -> OperatorCommand | None:
        if not self._connected:
            return None
        event = self.device.update()
        if event is not PadEvent.NONE:
            self._on_plug()
        raw = self._raw = self.device.read()
        if not raw:
            return self._command(now_s, False, None)
        if event is PadEvent.ATTACHED:
            self._calibrate(raw)
        held = {name: self._held(name, raw) for name in self.mapping.buttons.values()}
        held.update({n: self._held(n, raw) for n in (self.mapping.next_joint, self.mapping.prev_joint)})
        # the first read after connecting or plugging in is the baseline: a button already down is no press
        pressed = {n for n, down in held.items() if down and not self._prev[n]} if self._prev else set()
        self._prev = held
        self._actions(pressed, held, raw)
        enable = self.armed and held[self.mapping.buttons["deadman"]]
        return self._command(now_s, enable, raw if enable else None)

    # -- inside a poll ----------------------------------------------------------------------------------
    def _held(self, control: str, raw: dict[str, float]) -> bool:
        return raw[control] > self.mapping.bands.trigger_press if control in TRIGGERS else raw[control] > 0.5

    def _calibrate(self, raw: dict[str, float]) -> None:
        refused = self.calibration.calibrate({n: raw[n] for n in self.mapping.analog_inputs()})
        self.message = refused
        self.armed = False

    def _actions(self, pressed: set[str], held: dict[str, bool], raw: dict[str, float]) -> None:
        b = self.mapping.buttons
        if held[b["estop"]]:
            self.estopped, self.armed = True, False
        elif b["estop_reset"] in pressed and self.estopped:
            self.estopped = False
        if b["recalibrate"] in pressed:
            self._calibrate(raw)
        if not held[b["deadman"]]:
            self.armed = False
        elif b["deadman"] in pressed:
            self.armed = self.calibration.calibrated and not self.estopped
        if b["gripper"] in pressed:
            self.gripper = Gripper.OPEN if self.gripper is Gripper.CLOSE else Gripper.CLOSE
        switches = False  # a switch changes what the sticks mean: it takes effect on the next dead-man press
        if b["frame"] in pressed:
            self.frame, switches = (Frame.TOOL if self.frame is Frame.BASE else Frame.BASE), True
        if b["mode"] in pressed:
            self.mode, switches = (Mode.JOINT_JOG if self.mode is Mode.TWIST else Mode.TWIST), True
        if "layer" in b and b["layer"] in pressed:
            self.layer, switches = ("alt" if self.layer == "main" else "main"), True
        steps = self.mapping.speed_steps
        i = steps.index(self.speed_scale)
        if b["speed_up"] in pressed:
            self.speed_scale = steps[min(i + 1, len(steps) - 1)]
        if b["speed_down"] in pressed:
            self.speed_scale = steps[max(i - 1, 0)]
        if self.mode is Mode.JOINT_JOG:
            step = int(self.mapping.next_joint in pressed) - int(self.mapping.prev_joint in pressed)
            self.joint = (self.joint + step) % len(self.joint_names)
            switches = switches or step != 0
        if switches:
            self.armed = False

    def _value(self, binding: Binding, raw: dict[str, float]) -> float:
        """Calibrated, banded value in [-1, 1] of one binding."""
        bands, cal = self.mapping.bands, self.calibration
        if binding.axis:
            return binding.sign * bands.apply(cal.apply(binding.axis, raw[binding.axis], bipolar=True)) + 0.0
        total = 0.0
        for control, sign in ((binding.plus, 1.0), (binding.minus, -1.0)):
            if control:
                total += sign * bands.apply(cal.apply(control, raw[control], bipolar=False))
        return max(-1.0, min(1.0, total))

    def _command(self, now_s: float, enable: bool, raw: dict[str, float] | None) -> OperatorCommand:
        twist = [0.0] * 6
        jog = [0.0] * len(self.joint_names) if self.mode is Mode.JOINT_JOG else None
        if raw is not None and jog is not None:
            jog[self.joint] = self._value(self.mapping.jog, raw)
        elif raw is not None:
            for axis, binding in self.mapping.twist.items():
                if binding.layer in ("any", self.layer):
                    twist[TASK_AXES.index(axis)] = self._value(binding, raw)
        return OperatorCommand(timestamp_s=now_s, enable=enable, mode=self.mode, twist=tuple(twist),
                               frame=self.frame, jog=None if jog is None else tuple(jog), gripper=self.gripper,
                               speed_scale=self.speed_scale, source=self.name)

    def send_feedback(self, feedback: Feedback) -> None:
        """Rumble: high-frequency motor with the safety limiter's severity, low-frequency on contact. A request
        lasts ``RUMBLE_MS`` and is renewed every ``RUMBLE_RENEW_S`` of loop time while its cause lasts. The LED
        (where the pad has one) takes the interface light's colour."""
        if not self._connected:
            return
        high = self.mapping.limit_rumble_gain * feedback.severity if feedback.limiter else 0.0
        low = self.mapping.contact_rumble if feedback.in_contact else 0.0
        last_low, last_high, last_t = self._rumble
        changed = abs(low - last_low) > 1e-3 or abs(high - last_high) > 1e-3
        renew = (low > 0 or high > 0) and feedback.time_s - last_t >= RUMBLE_RENEW_S
        if changed or renew:
            self.device.rumble(low, high, RUMBLE_MS)
            self._rumble = (low, high, feedback.time_s)
        rgb = feedback.interface.rgb
        if rgb != self._led and self.device.set_led(rgb):  # set on change only; a plugged-in pad gets it anew
            self._led = rgb

    def feedback_state(self) -> dict[str, float]:
        """What the pad was last told: rumble strengths in [0, 1] and the LED colour (0..255; -1 without an LED)."""
        low, high, _ = self._rumble
        r, g, b = self._led if self._led is not None else (-1, -1, -1)
        return {"rumble_low": low, "rumble_high": high, "led_r": float(r), "led_g": float(g), "led_b": float(b)}

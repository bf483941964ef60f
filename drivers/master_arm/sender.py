"""What the master-arm driver sends down each downlink slot: the loop's Feedback turned into a downlink frame.

Lights: the interface light's state code and RGB (Table 2), the manipulator light's code (Table 3); a state name
the protocol does not know is sent as the fault / error code (a red light rather than a wrong one). Force: the
law of :mod:`drivers.master_arm.force_feedback` on the master's own mapped angles, per encoder channel through
the calibration (``sign * tau``; a joint without a channel gets none), enabled only while the dead-man is held on
a trusted link and no e-stop is latched.
"""

from __future__ import annotations

import numpy as np

from app.core.feedback import Feedback
from drivers.master_arm.calibration import Calibration
from drivers.master_arm.downlink import (
    FLAG_BITS,
    FORCE_FULL_SCALE,
    INTERFACE_LIGHTS,
    MANIPULATOR_LIGHTS,
    DownlinkFrame,
    DownlinkWriter,
    encode_downlink,
)
from drivers.master_arm.force_feedback import ForceFeedbackLaw
from drivers.master_arm.protocol import N_ENCODERS

VELOCITY_TAU_S = 0.05  # low-pass time constant [s] of the master's joint speed estimate (for the wall damper)
VELOCITY_RESET_S = 0.2  # a gap between slots longer than this [s] restarts the estimate at rest


class DownlinkSender:
    """Builds and writes downlink frames (see the module docstring).

    Args:
        lower, upper: the slave's joint limits [rad], shape (n,): where the walls stand.
        law: the force-feedback law; rate_hz: downlink frames per second at most [Hz].
    """

    def __init__(self, lower: np.ndarray, upper: np.ndarray, law: ForceFeedbackLaw, rate_hz: float) -> None:
        self.lower, self.upper, self.law = np.asarray(lower, float), np.asarray(upper, float), law
        self.writer = DownlinkWriter(rate_hz)
        self.sent: DownlinkFrame | None = None
        self.torque_nm = np.zeros(N_ENCODERS)  # per channel, as last sent
        self._q: np.ndarray | None = None
        self._qd = np.zeros(len(self.lower))
        self._t = -np.inf

    def _speed(self, q: np.ndarray, t_s: float) -> np.ndarray:
        """Low-passed master joint speed [rad/s] (n,) from the mapped angles at successive slots."""
        dt = t_s - self._t
        if self._q is None or not 0 < dt <= VELOCITY_RESET_S or not np.isfinite(self._q).all():
            self._qd = np.zeros_like(q)
        else:
            alpha = dt / (VELOCITY_TAU_S + dt)
            self._qd = self._qd + alpha * ((q - self._q) / dt - self._qd)
        self._q, self._t = q.copy(), t_s
        return self._qd

    def frame(self, feedback: Feedback, calibration: Calibration, q_master: np.ndarray, enabled: bool,
              t_s: float) -> DownlinkFrame:
        """The frame for ``feedback`` with the master at mapped angles ``q_master`` [rad] (n,) at time ``t_s`` [s]."""
        enabled = enabled and not feedback.estop
        qd = self._speed(np.asarray(q_master, dtype=float), t_s)
        jac = np.array(feedback.tool_jacobian, dtype=float) if feedback.tool_jacobian else None
        wrench = np.array(feedback.contact_wrench_world, dtype=float) if feedback.contact_wrench_world else None
        tau = self.law.torques(enabled, q_master, qd, self.lower, self.upper, jac, wrench)  # (n,) [N m]
        channel_tau = np.zeros(N_ENCODERS)
        for i, joint in enumerate(calibration.joints):
            if joint.channel is not None:
                channel_tau[joint.channel] = joint.sign * tau[i]
        self.torque_nm = channel_tau
        forces = tuple(round(FORCE_FULL_SCALE * float(f)) for f in self.law.fractions(channel_tau))
        interface, manipulator = feedback.interface.state, feedback.manipulator.state
        flags = {"force_feedback": enabled, "estop": feedback.estop, "fault": feedback.fault,
                 "contact": feedback.in_contact, "limiter": bool(feedback.limiter), "holding": feedback.holding}
        return DownlinkFrame(
            seq=self.writer.seq,
            interface=INTERFACE_LIGHTS.index(interface) if interface in INTERFACE_LIGHTS else 3,
            rgb=feedback.interface.rgb,
            manipulator=MANIPULATOR_LIGHTS.index(manipulator) if manipulator in MANIPULATOR_LIGHTS else 3,
            forces=forces, flags=sum(FLAG_BITS[k] for k, on in flags.items() if on),
            severity=round(255 * feedback.severity))

    def send(self, port: object, feedback: Feedback, calibration: Calibration, q_master: np.ndarray,
             enabled: bool, t_s: float) -> None:
        """Send the frame for this tick if a downlink slot is due (never blocks)."""
        if not self.writer.due(t_s):
            return
        frame = self.frame(feedback, calibration, q_master, enabled, t_s)
        self.writer.send(port, encode_downlink(frame), t_s)
        self.sent = frame

    def off(self, port: object, t_s: float) -> None:
        """Best effort on disconnect: one frame with the lights dark and force feedback off."""
        self.torque_nm = np.zeros(N_ENCODERS)
        self.writer.send(port, encode_downlink(DownlinkFrame(seq=self.writer.seq)), t_s, force=True)

    def state(self) -> dict[str, float]:
        """What was sent last, for the recording: light codes, LED RGB, flags, torque [N m] per channel."""
        frame = self.sent
        if frame is None:
            return {}
        state = {"interface_light": float(frame.interface), "manipulator_light": float(frame.manipulator),
                 "led_r": float(frame.rgb[0]), "led_g": float(frame.rgb[1]), "led_b": float(frame.rgb[2]),
                 "force_feedback": float(frame.flag("force_feedback")), "flags": float(frame.flags),
                 "seq": float(frame.seq)}
        state.update({f"torque_{c}_nm": float(t) for c, t in enumerate(self.torque_nm)})
        return state

"""The loop's per-tick :class:`~app.core.feedback.Feedback` on the wire (kind 8, ``hmm/<sid>/feedback``), so a
station hands its own driver the same feedback a local session would (``Driver.send_feedback``).

Layout after the header: f64 loop time [s]; the interface light, then the manipulator light, each as str state,
str colour, 3 u8 red/green/blue, str reason; str limiter; f64 severity in [0, 1]; vec limit distances [rad]
(NaN allowed: a non-finite joint state); u8 flags (bit 0 in_contact, 1 holding, 2 estop, 3 fault); u8 gripper;
vec contact wrench in world axes and vec contact wrench in tool axes (each 0 or 6: force [N], moment [N m]);
u8 n, the tool Jacobian's columns (0: none), then 6 n f64 row-major (linear rows first); f64 grip force [N].
"""

from __future__ import annotations

from dataclasses import dataclass

from app.core.command import Gripper
from app.core.errors import CommandError
from app.core.feedback import Feedback, LightState
from app.core.remote.codec import ProtocolError, Reader, Writer
from app.core.remote.messages import GRIPPERS

FLAGS = ("in_contact", "holding", "estop", "fault")


def _light(w: Writer, light: LightState) -> None:
    w.str(light.state).str(light.colour).u8(light.rgb[0]).u8(light.rgb[1]).u8(light.rgb[2]).str(light.reason)


def _read_light(r: Reader) -> LightState:
    state, colour = r.str(), r.str()
    rgb = (r.u8(), r.u8(), r.u8())
    return LightState(state, colour, rgb, r.str())


@dataclass(frozen=True)
class FeedbackMessage:
    """One tick's Feedback."""

    KIND = 8
    feedback: Feedback

    def encode(self) -> bytes:
        f = self.feedback
        w = Writer(self.KIND).f64(f.time_s)
        _light(w, f.interface)
        _light(w, f.manipulator)
        flags = sum(1 << i for i, name in enumerate(FLAGS) if getattr(f, name))
        w.str(f.limiter).f64(f.severity).vec(tuple(f.limit_distance_rad)).u8(flags)
        w.u8(GRIPPERS.index(Gripper(f.gripper).value))
        w.vec(tuple(f.contact_wrench_world)).vec(tuple(f.contact_wrench_tool))
        columns = len(f.tool_jacobian[0]) if f.tool_jacobian else 0
        w.u8(columns).floats(tuple(v for row in f.tool_jacobian for v in row))
        return w.f64(f.gripper_force_n).bytes()

    @classmethod
    def decode(cls, data: bytes) -> FeedbackMessage:
        r = Reader(data, cls.KIND)
        time_s, interface, manipulator = r.f64(), _read_light(r), _read_light(r)
        limiter, severity, distances, flags = r.str(), r.f64(), r.vec(finite=False), r.u8()
        gripper = r.choice(GRIPPERS, "gripper")
        world, tool, columns = r.vec(finite=False) or (), r.vec(finite=False) or (), r.u8()
        flat = r.floats(6 * columns, finite=False)
        jacobian = tuple(flat[i * columns:(i + 1) * columns] for i in range(6)) if columns else ()
        grip = r.f64()
        r.end()
        if flags >> len(FLAGS):
            raise ProtocolError(f"feedback flags {flags:#04x} set reserved bits")
        named = {name: bool(flags >> i & 1) for i, name in enumerate(FLAGS)}
        try:
            return cls(Feedback(time_s, interface, manipulator, limiter, severity, distances or (),
                                gripper=Gripper(gripper), contact_wrench_world=world, contact_wrench_tool=tool,
                                tool_jacobian=jacobian, gripper_force_n=grip, **named))
        except CommandError as exc:
            raise ProtocolError(f"feedback out of range: {exc}") from None

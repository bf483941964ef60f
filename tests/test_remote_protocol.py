"""The remote wire format (app/core/remote, docs/remote.md): every message round-trips bit for bit, the documented
layout is the encoded one byte for byte, and nothing but a well-formed message of the expected kind decodes:
random bytes, damaged messages and well-checksummed but out-of-range ones are rejected with ProtocolError."""

from __future__ import annotations

import json
import math
import struct
import zlib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from app.core.command import Gripper, Mode, OperatorCommand
from app.core.errors import ConfigError
from app.core.feedback import Feedback, LightState
from app.core.observation import Waypoint
from app.core.remote.codec import ProtocolError, Writer
from app.core.remote.feedback import FeedbackMessage
from app.core.remote.info import SessionDescription
from app.core.remote.keys import KeySpace
from app.core.remote.messages import (
    ClockReply,
    ClockRequest,
    CommandMessage,
    ControlReply,
    ControlRequest,
    EstopMessage,
    EventMessage,
    FrameMessage,
)
from app.core.remote.state import StateMessage

JPEG = bytes.fromhex("ffd8ffe000104a46494600") + bytes(range(40)) + bytes.fromhex("ffd9")
COMMAND = CommandMessage(7, OperatorCommand(timestamp_s=1234.000123, enable=True, twist=(0.1, -0.2, 0.3, 0, 0.5, -1.0),
                                            gripper=Gripper.CLOSE, speed_scale=0.37, source="scripted"), finished=True)
JOG = CommandMessage(8, OperatorCommand(timestamp_s=1.5, enable=True, mode=Mode.JOINT_JOG, jog=(0.1,) * 7,
                                        source="gamepad é"))
TARGETS = CommandMessage(9, OperatorCommand(timestamp_s=2.5, enable=True, mode=Mode.JOINT_POSITION,
                                            joint_targets=(0.1, -0.2, 0.3, 0.4, -0.5, 0.6, 1 / 3)))
STATE = StateMessage(42, 0.42, 99.5, "s1", "fault", "station s2 lost", estop=True, armed=False, enable=False,
                     in_contact=True, success=False, finished=False, echo_seq=41, command_age_s=0.0123,
                     mode="joint_jog",
                     frame="tool", gripper="open", speed_scale=0.5, limiter="velocity", severity=0.25,
                     gripper_opening_m=0.04, q=(0.1,) * 7, qd=(-0.01,) * 7, tool_position=(1.0, 2.0, 3.0),
                     tool_rotation=tuple(np.eye(3).ravel().tolist()), phase="carried", progress=0.5)
FEEDBACK = Feedback(3.0, LightState("fault", "red", (230, 30, 30), "e-stop"), LightState("on", "blue", (40, 110, 255)),
                    "singularity", 0.7, (0.1, math.nan, -0.01), True, Gripper.CLOSE, True, True, True,
                    (1.0, -2.0, 3.5, 0.1, 0.2, -0.3), (0.5,) * 6, tuple((0.1 * i, -0.2, 0.3) for i in range(6)), 12.5)
MESSAGES = [COMMAND, JOG, TARGETS, EstopMessage(3, 10.25, True), EstopMessage(4, 11.0, False),
            ControlRequest("station-1", True), ControlRequest("s2", False), ControlReply("refused", "station-1"),
            ClockRequest(5.5), ClockReply(5.5, 1e6 + 0.125), STATE, FeedbackMessage(FEEDBACK),
            EventMessage(1.25, "grasp", "pin grasped (constraint)", "warn"), FrameMessage(0.3, 100.3, JPEG)]
DECODERS = sorted({type(m) for m in MESSAGES}, key=lambda t: t.KIND)


def fuzz(n: int) -> settings:
    return settings(max_examples=n, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow])


def _same(a: object, b: object) -> bool:
    """Equal, with NaN equal to NaN (the feedback's limit distances may be NaN)."""
    return repr(a) == repr(b)


@pytest.mark.parametrize("msg", MESSAGES, ids=lambda m: type(m).__name__)
def test_every_message_round_trips_bit_for_bit(msg) -> None:
    back = type(msg).decode(msg.encode())
    assert _same(back, msg)
    if isinstance(msg, CommandMessage):
        assert back.command.source == msg.command.source  # source is not part of command equality


def test_the_command_layout_is_the_documented_one_byte_for_byte() -> None:
    c = COMMAND.command
    body = struct.pack("<2sBBIdBBBBd6dBBH", b"HM", 1, 1, 7, c.timestamp_s, 0b11, 0, 0, 1, 0.37, *c.twist, 0xFF, 0xFF,
                       8) + b"scripted"
    assert COMMAND.encode() == body + struct.pack("<I", zlib.crc32(body))
    assert len(CommandMessage(1, OperatorCommand(timestamp_s=0.0)).encode()) == 84  # docs/remote.md: 84 bytes


def test_a_state_gives_the_observation_its_driver_is_handed() -> None:
    obs = STATE.observation()
    assert obs.q.shape == (7,) and obs.tool_rotation.shape == (3, 3) and obs.in_contact and obs.limiter == "velocity"
    assert np.array_equal(obs.tool_position, [1.0, 2.0, 3.0])


@fuzz(300)
@given(st.binary(max_size=200))
def test_random_bytes_never_decode(data: bytes) -> None:
    for decoder in DECODERS:
        with pytest.raises(ProtocolError):
            decoder.decode(data)


@fuzz(300)
@given(st.sampled_from(MESSAGES), st.data())
def test_damaged_messages_are_always_rejected(msg, data) -> None:
    raw = bytearray(msg.encode())
    kind = data.draw(st.sampled_from(["flip", "truncate", "insert"]))
    if kind == "flip":
        bit = data.draw(st.integers(0, len(raw) * 8 - 1))
        raw[bit // 8] ^= 1 << (bit % 8)
    elif kind == "truncate":
        del raw[data.draw(st.integers(0, len(raw) - 1)):]
    else:
        pos = data.draw(st.integers(0, len(raw)))
        raw[pos:pos] = data.draw(st.binary(min_size=1, max_size=8))
    with pytest.raises(ProtocolError):
        type(msg).decode(bytes(raw))


def test_a_message_of_another_kind_or_version_is_rejected() -> None:
    with pytest.raises(ProtocolError, match="kind 7 where kind 1"):
        CommandMessage.decode(STATE.encode())
    body = Writer(5).f64(1.0).bytes()[:-4]
    newer = body[:2] + b"\x02" + body[3:]
    with pytest.raises(ProtocolError, match="version 2"):
        ClockRequest.decode(newer + struct.pack("<I", zlib.crc32(newer)))


@pytest.mark.parametrize("field, value, match", [
    ("twist", (2.0, 0, 0, 0, 0, 0), "out of range"), ("speed", 1.5, "out of range"),
    ("stamp", math.nan, "non-finite"), ("flags", 0b100, "reserved bits"), ("mode", 3, "mode index 3")])
def test_a_well_checksummed_out_of_range_command_is_rejected(field, value, match) -> None:
    twist = value if field == "twist" else (0.0,) * 6
    w = Writer(1).u32(1).f64(value if field == "stamp" else 0.0).u8(value if field == "flags" else 1)
    w.u8(value if field == "mode" else 0).u8(0).u8(2).f64(value if field == "speed" else 1.0).floats(twist)
    with pytest.raises(ProtocolError, match=match):
        CommandMessage.decode(w.vec(None).vec(None).str("").bytes())


def _description() -> SessionDescription:
    plan = (Waypoint(np.array([0.5, 0.0, 1.0]), np.eye(3), Gripper.CLOSE, 0.2, 0.002, 0.01, 0.5, "grasp"),
            Waypoint(np.array([0.5, 0.1, 1.0]), label="lift"))
    return SessionDescription("pin_place", 100.0, 0.1, ("j1", "j2"), (-1.0, -2.0), (1.0, 2.0), (0.0, 0.5),
                              ("head", "tool"), plan)


def test_the_session_description_round_trips_with_the_plan() -> None:
    back = SessionDescription.decode(_description().encode())
    assert back.joint_names == ("j1", "j2") and back.cameras == ("head", "tool") and back.stale_after_s == 0.1
    first, second = back.waypoints
    assert np.array_equal(first.rotation, np.eye(3)) and first.gripper is Gripper.CLOSE and first.label == "grasp"
    assert second.rotation is None and np.array_equal(second.position, [0.5, 0.1, 1.0])


@pytest.mark.parametrize("change, match", [
    (lambda d: d.update(version=2), "version 1"), (lambda d: d.pop("lower"), "lacks"),
    (lambda d: d.update(lower=[0.0]), "one value per joint"), (lambda d: d.update(home=[0, float("inf")]), "finite"),
    (lambda d: d["waypoints"][0].update(gripper="squeeze"), "open, close, hold"),
    (lambda d: d["waypoints"][0].update(position=[1, 2]), "3 finite numbers")])
def test_a_bad_session_description_is_rejected(change, match) -> None:
    data = json.loads(_description().encode())
    change(data)
    with pytest.raises(ProtocolError, match=match):
        SessionDescription.decode(json.dumps(data).encode())
    with pytest.raises(ProtocolError, match="UTF-8 JSON"):
        SessionDescription.decode(b"\xff{")


def test_key_expressions_live_under_one_session_id() -> None:
    keys = KeySpace("lab-2")
    assert keys.command("s1") == "hmm/lab-2/command/s1" and keys.camera() == "hmm/lab-2/camera/*"
    assert keys.last_chunk("hmm/lab-2/estop/observer_3") == "observer_3" and keys.last_chunk("a/b/c d") == ""
    with pytest.raises(ConfigError, match="letters, digits"):
        KeySpace("lab/2")

"""The phone's own UDP packet: one UTF-8 JSON object per datagram, optionally signed.

Example (``rotation_vector`` may be replaced by ``"orientation_rad": {"azimuth": a, "pitch": p, "roll": r}``)::

    {"version": 1, "seq": 1718000000123, "timestamp_s": 12.345,
     "gravity_mps2": [0.0, 6.93, 6.93],
     "rotation_vector": [0.3827, 0.0, 0.0, 0.9239],
     "buttons": {"forward": true, "backward": false, "orientation": false, "actuate": true, "tool": false}}

``gravity_mps2`` is Android's gravity sensor in device axes (x right, y up the screen, z out of it; flat on a
table it reads (0, 0, +9.81)); ``rotation_vector`` is Android's rotation vector (x, y, z[, w]); button names
left out are released. With a pairing key the datagram is ``BODY + b"\\n" + hex(HMAC-SHA256(key, BODY))``.
Every check that fails raises :class:`PacketRejected` naming the counter it increments.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import math
from dataclasses import asdict, dataclass, fields
from typing import Any

from drivers.phone.orientation import STANDARD_GRAVITY, matrix_from_quaternion, orientation_from_matrix

VERSION = 1
MAX_SEQ = 2**63 - 1
GRAVITY_RANGE_MPS2 = (0.5 * STANDARD_GRAVITY, 1.5 * STANDARD_GRAVITY)  # accepted |gravity| [m/s^2]
ANGLE_TOL_RAD = 1e-6
ROTATION_TOL = 1e-3  # rotation vector |(x, y, z)| may exceed 1 by this (3-decimal rounding: up to 8.7e-4)
TOP_KEYS = {"version", "seq", "timestamp_s", "gravity_mps2", "rotation_vector", "orientation_rad", "buttons"}


class PacketRejected(Exception):
    """A datagram the driver drops; ``counter`` names the count it increments."""

    def __init__(self, counter: str, message: str) -> None:
        super().__init__(message)
        self.counter = counter


@dataclass(frozen=True)
class PhoneButtons:
    """The on-screen (or console) buttons; each True while held."""

    forward: bool = False
    backward: bool = False
    orientation: bool = False
    actuate: bool = False
    tool: bool = False

    def __or__(self, other: PhoneButtons) -> PhoneButtons:
        return PhoneButtons(**{f.name: getattr(self, f.name) or getattr(other, f.name) for f in fields(self)})


BUTTON_NAMES = tuple(f.name for f in fields(PhoneButtons))


@dataclass(frozen=True)
class PhoneSample:
    """What one datagram said (None: not carried by this datagram).

    Attributes:
        source: "project", "sensagram" or "sensorstream".
        seq: sequence number (project format only).
        phone_time_s: the phone's timestamp [s].
        gravity_mps2: gravity reading [m/s^2] in device axes, shape (3,).
        orientation_rad: (azimuth, pitch, roll) [rad], Android's getOrientation convention.
        buttons: button states (project format only).
    """

    source: str
    seq: int | None = None
    phone_time_s: float | None = None
    gravity_mps2: tuple[float, float, float] | None = None
    orientation_rad: tuple[float, float, float] | None = None
    buttons: PhoneButtons | None = None


def number(value: object, what: str) -> float:
    """A finite JSON number as float (bools and strings are schema errors)."""
    if type(value) not in (int, float):
        raise PacketRejected("schema", f"{what} must be a number, got {type(value).__name__}")
    try:
        out = float(value)  # type: ignore[arg-type]
    except OverflowError:
        raise PacketRejected("non_finite", f"{what} overflows a float") from None
    if not math.isfinite(out):
        raise PacketRejected("non_finite", f"{what} is not finite")
    return out


def numbers(value: object, what: str, sizes: tuple[int, ...]) -> tuple[float, ...]:
    """A JSON array of finite numbers whose length is one of ``sizes``."""
    if not isinstance(value, list) or len(value) not in sizes:
        raise PacketRejected("schema", f"{what} must be an array of {' or '.join(map(str, sizes))} numbers")
    return tuple(number(v, f"{what}[{i}]") for i, v in enumerate(value))


def checked_gravity(g: tuple[float, ...]) -> tuple[float, float, float]:
    """Gravity [m/s^2] (3,) whose magnitude is plausible for a hand-held device."""
    norm = math.sqrt(sum(c * c for c in g))
    if not GRAVITY_RANGE_MPS2[0] <= norm <= GRAVITY_RANGE_MPS2[1]:
        raise PacketRejected("out_of_range", f"|gravity| = {norm:.3g} m/s^2 outside {GRAVITY_RANGE_MPS2}")
    return (g[0], g[1], g[2])


def orientation_from_rotation_vector(v: tuple[float, ...]) -> tuple[float, float, float]:
    """(azimuth, pitch, roll) [rad] from Android's rotation vector (x, y, z[, w]).

    Three components stand for the unit quaternion (x, y, z, sqrt(1 - |xyz|^2)), as SensorManager reads them;
    apps that round them (Sensorstream: 3 decimals) may overshoot |xyz| = 1 by up to ``ROTATION_TOL``.
    """
    if any(abs(c) > 1.1 for c in v[:4]):  # a unit quaternion's components; also keeps the squares finite
        raise PacketRejected("out_of_range", f"rotation vector component beyond +/-1: {_brief(v[:4])}")
    xyz = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if len(v) == 3:
        if xyz > 1.0 + ROTATION_TOL:
            raise PacketRejected("out_of_range", f"rotation vector |(x, y, z)| = {xyz:.4f} exceeds 1 (+{ROTATION_TOL} "
                                 "for rounding): not a rotation")
        q = (v[0], v[1], v[2], math.sqrt(max(0.0, 1.0 - xyz * xyz)))
    else:
        q = (v[0], v[1], v[2], v[3])
    norm = math.sqrt(sum(c * c for c in q))
    if not 0.9 <= norm <= 1.1:
        raise PacketRejected("out_of_range", f"rotation vector quaternion |q| = {norm:.4f} is not about 1")
    return orientation_from_matrix(matrix_from_quaternion(*(c / norm for c in q)))


def _brief(values: tuple[float, ...]) -> str:
    return "(" + ", ".join(f"{c:.4g}" for c in values) + ")"


def checked_orientation(azimuth: float, pitch: float, roll: float) -> tuple[float, float, float]:
    """Angles [rad] within Android's ranges: azimuth [-pi, 2 pi], pitch and roll [-pi, pi]."""
    if not -math.pi - ANGLE_TOL_RAD <= azimuth <= 2 * math.pi + ANGLE_TOL_RAD:
        raise PacketRejected("out_of_range", f"azimuth {azimuth:.3g} rad outside [-pi, 2 pi]")
    for name, value in (("pitch", pitch), ("roll", roll)):
        if abs(value) > math.pi + ANGLE_TOL_RAD:
            raise PacketRejected("out_of_range", f"{name} {value:.3g} rad outside [-pi, pi]")
    return azimuth, pitch, roll


def _reject_constant(name: str) -> Any:
    raise PacketRejected("non_finite", f"JSON constant {name} is not a finite number")


def load_json(text: str) -> object:
    """Parse JSON text; NaN/Infinity, malformed or absurdly nested input is rejected."""
    try:
        return json.loads(text, parse_constant=_reject_constant)
    except (ValueError, RecursionError) as exc:
        raise PacketRejected("malformed", f"not JSON: {exc}") from None


def verify(data: bytes, key: bytes) -> bytes:
    """The body of a signed datagram (``BODY\\nHEX``) whose HMAC-SHA256 matches ``key``."""
    body, _, signature = data.rpartition(b"\n")
    expected = hmac.new(key, body, hashlib.sha256).hexdigest().encode()
    if not hmac.compare_digest(expected, signature.strip()):
        raise PacketRejected("bad_hmac", "missing or wrong HMAC-SHA256 signature")
    return body


def sign(body: bytes, key: bytes) -> bytes:
    """``body`` with its HMAC-SHA256 signature line appended."""
    return body + b"\n" + hmac.new(key, body, hashlib.sha256).hexdigest().encode()


def parse_project(doc: dict) -> PhoneSample:
    """Validate a decoded project packet (see the module docstring)."""
    unknown = set(doc) - TOP_KEYS
    if unknown:
        raise PacketRejected("schema", f"unknown keys {sorted(unknown)}; valid: {sorted(TOP_KEYS)}")
    if doc.get("version") != VERSION or type(doc.get("version")) is not int:
        raise PacketRejected("schema", f"version must be {VERSION}")
    seq = doc.get("seq")
    if type(seq) is not int or not 0 <= seq <= MAX_SEQ:
        raise PacketRejected("schema", "seq must be an integer in [0, 2^63)")
    stamp = number(doc.get("timestamp_s"), "timestamp_s")
    gravity = checked_gravity(numbers(doc.get("gravity_mps2"), "gravity_mps2", (3,)))
    if ("rotation_vector" in doc) == ("orientation_rad" in doc):
        raise PacketRejected("schema", "give exactly one of rotation_vector and orientation_rad")
    if "rotation_vector" in doc:
        orientation = orientation_from_rotation_vector(numbers(doc["rotation_vector"], "rotation_vector", (3, 4)))
    else:
        angles = doc["orientation_rad"]
        if not isinstance(angles, dict) or set(angles) != {"azimuth", "pitch", "roll"}:
            raise PacketRejected("schema", "orientation_rad must be {azimuth, pitch, roll}")
        orientation = checked_orientation(*(number(angles[k], k) for k in ("azimuth", "pitch", "roll")))
    buttons = doc.get("buttons", {})
    if not isinstance(buttons, dict) or not set(buttons) <= set(BUTTON_NAMES):
        raise PacketRejected("schema", f"buttons must be an object with keys among {BUTTON_NAMES}")
    if not all(type(v) is bool for v in buttons.values()):
        raise PacketRejected("schema", "button states must be true or false")
    return PhoneSample("project", seq, stamp, gravity, orientation, PhoneButtons(**buttons))


def encode_project(seq: int, timestamp_s: float, gravity_mps2: tuple[float, ...],
                   rotation_vector: tuple[float, ...], buttons: PhoneButtons, key: bytes | None = None) -> bytes:
    """A project datagram (signed when ``key`` is given)."""
    doc = {"version": VERSION, "seq": seq, "timestamp_s": round(timestamp_s, 6),
           "gravity_mps2": [round(float(g), 5) for g in gravity_mps2],
           "rotation_vector": [round(float(c), 6) for c in rotation_vector], "buttons": asdict(buttons)}
    body = json.dumps(doc, separators=(",", ":")).encode()
    return body if key is None else sign(body, key)

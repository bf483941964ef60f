"""The session description (``hmm/<sid>/info`` queryable): UTF-8 JSON, read once by a station at start.

It holds what a station needs to build its driver the way a local session does (the DriverContext: joint names,
limits, home, the world's plan for the scripted operator) and to show the session (world, cameras, rates).
Fields: ``format`` "hmm-remote-info", ``version`` 1, ``world`` str, ``loop_hz`` [Hz], ``stale_after_s`` [s] (the
server's watchdog), ``joint_names`` [str], ``lower``/``upper``/``home`` [rad] (one per joint), ``cameras`` [str],
``waypoints``: objects with ``position`` [m] (3), ``rotation`` (9 row-major, or null), ``gripper``
(open/close/hold), ``dwell_s``, ``tolerance_m``, ``tolerance_rad``, ``speed_scale``, ``label``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np

from app.core.command import Gripper
from app.core.observation import Waypoint
from app.core.remote.codec import ProtocolError

FORMAT, VERSION = "hmm-remote-info", 1


def _numbers(value: object, what: str, length: int | None = None) -> tuple[float, ...]:
    if not isinstance(value, list) or (length is not None and len(value) != length) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value):
        want = f"{length} finite numbers" if length is not None else "a list of finite numbers"
        raise ProtocolError(f"session description: {what} must be {want}, got {value!r}"[:300])
    return tuple(float(v) for v in value)


@dataclass(frozen=True)
class SessionDescription:
    """What the server tells a station about the session (see module docstring)."""

    world: str
    loop_hz: float
    stale_after_s: float
    joint_names: tuple[str, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    home: tuple[float, ...]
    cameras: tuple[str, ...] = ()
    waypoints: tuple[Waypoint, ...] = ()

    def __post_init__(self) -> None:
        n = len(self.joint_names)
        if not n or any(len(v) != n for v in (self.lower, self.upper, self.home)):
            raise ProtocolError(f"session description: lower, upper and home need one value per joint ({n})")
        if not (self.loop_hz > 0 and self.stale_after_s > 0):
            raise ProtocolError("session description: loop_hz and stale_after_s must be > 0")

    def encode(self) -> bytes:
        plan = [{"position": [float(v) for v in w.position],
                 "rotation": None if w.rotation is None else [float(v) for v in np.ravel(w.rotation)],
                 "gripper": w.gripper.value, "dwell_s": w.dwell_s, "tolerance_m": w.tolerance_m,
                 "tolerance_rad": w.tolerance_rad, "speed_scale": w.speed_scale, "label": w.label}
                for w in self.waypoints]
        data = {"format": FORMAT, "version": VERSION, "world": self.world, "loop_hz": self.loop_hz,
                "stale_after_s": self.stale_after_s, "joint_names": list(self.joint_names),
                "lower": list(self.lower), "upper": list(self.upper), "home": list(self.home),
                "cameras": list(self.cameras), "waypoints": plan}
        return json.dumps(data, separators=(",", ":")).encode("utf-8")

    @classmethod
    def decode(cls, payload: bytes) -> SessionDescription:
        try:
            data = json.loads(bytes(payload).decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ProtocolError(f"session description is not UTF-8 JSON ({exc})") from None
        if not isinstance(data, dict) or data.get("format") != FORMAT or data.get("version") != VERSION:
            raise ProtocolError(f"session description is not {FORMAT!r} version {VERSION}; update the older side")
        try:
            plan = tuple(_waypoint(w) for w in data["waypoints"])
            names = data["joint_names"]
            if not isinstance(names, list) or not all(isinstance(v, str) for v in names):
                raise ProtocolError("session description: joint_names must be a list of strings")
            cameras = data["cameras"]
            if not isinstance(cameras, list) or not all(isinstance(v, str) for v in cameras):
                raise ProtocolError("session description: cameras must be a list of strings")
            loop_hz, stale = _numbers([data["loop_hz"], data["stale_after_s"]], "loop_hz, stale_after_s", 2)
            return cls(str(data["world"]), loop_hz, stale, tuple(names), _numbers(data["lower"], "lower"),
                       _numbers(data["upper"], "upper"), _numbers(data["home"], "home"), tuple(cameras), plan)
        except (KeyError, TypeError) as exc:
            raise ProtocolError(f"session description lacks or mistypes a field ({type(exc).__name__}: {exc})") \
                from None


def _waypoint(data: dict) -> Waypoint:
    rotation = data["rotation"]
    rot = None if rotation is None else np.array(_numbers(rotation, "waypoint rotation", 9)).reshape(3, 3)
    if data["gripper"] not in {g.value for g in Gripper}:
        raise ProtocolError(f"waypoint gripper {data['gripper']!r}; valid: {', '.join(g.value for g in Gripper)}")
    dwell, tol_m, tol_rad, speed = _numbers([data["dwell_s"], data["tolerance_m"], data["tolerance_rad"],
                                             data["speed_scale"]], "waypoint dwell/tolerances/speed", 4)
    return Waypoint(np.array(_numbers(data["position"], "waypoint position", 3)), rot, Gripper(data["gripper"]),
                    dwell, tol_m, tol_rad, speed, str(data["label"]))

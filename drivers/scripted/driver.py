"""The scripted operator: drives the tool through the world's waypoints like a person on a joystick.

It closes the loop on the observed tool pose (the Observation, as an operator sees the arm) and emits
the same normalised twists and dead-man a person would: stick deflection proportional to the pose
error, full deflection at ``full_stick_at_m`` [m] / ``full_stick_at_rad`` [rad] of error, saturated
as a vector (direction kept) at 1. At each reached waypoint it releases the dead-man, issues the
waypoint's gripper request and waits ``dwell_s``; after the last one it reports ``finished``.
"""

from __future__ import annotations

import math

import numpy as np

from app.core.command import Frame, Gripper, OperatorCommand
from app.core.errors import ConfigError
from app.core.observation import Observation, Waypoint
from app.robot.robot_model import rotation_error
from drivers.base import Driver, Health, HealthState
from drivers.scripted.config import ScriptedConfig


class ScriptedDriver(Driver):
    """A virtual operator following a list of task-space waypoints (closed loop on the tool pose)."""

    name = "scripted"

    def __init__(self, waypoints: list[Waypoint], config: ScriptedConfig | None = None) -> None:
        if not waypoints:
            raise ConfigError("scripted driver needs at least one waypoint; the world supplied none")
        self.waypoints = list(waypoints)
        self.config = config or ScriptedConfig()
        self._connected = False
        self.index = 0
        self._dwell_until: float | None = None
        self._gripper = Gripper.HOLD
        self._start_rotation: np.ndarray | None = None
        self._health_at = -1  # the waypoint index _health describes
        self._health = Health(HealthState.OK)

    @property
    def finished(self) -> bool:
        """True once every waypoint has been reached and its dwell has passed."""
        return self.index >= len(self.waypoints)

    def connect(self) -> None:
        self._connected = True

    def disconnect(self) -> None:
        self._connected = False

    @property
    def health(self) -> Health:
        if not self._connected:
            return Health(HealthState.DISCONNECTED, "not connected")
        if self._health_at != self.index:  # asked every tick; it changes once a waypoint
            self._health_at = self.index
            self._health = Health(HealthState.OK, f"waypoint {min(self.index + 1, len(self.waypoints))}/"
                                                  f"{len(self.waypoints)}")
        return self._health

    def poll(self, now_s: float, obs: Observation | None) -> OperatorCommand | None:
        if not self._connected or obs is None or self.finished:
            return OperatorCommand(timestamp_s=now_s, enable=False, gripper=self._gripper, source=self.name)
        if self._start_rotation is None:
            self._start_rotation = obs.tool_rotation.copy()
        wp = self.waypoints[self.index]
        if self._dwell_until is not None:  # at the waypoint: dead-man released, gripper request held
            if now_s >= self._dwell_until:
                self._dwell_until = None
                self.index += 1
            return OperatorCommand(timestamp_s=now_s, enable=False, gripper=self._gripper, source=self.name)
        target_rot = self._start_rotation if wp.rotation is None else wp.rotation
        e_pos = (wp.position - obs.tool_position).tolist()  # (3,) [m]
        e_rot = rotation_error(target_rot, obs.tool_rotation).tolist()  # (3,) [rad], world axes
        if math.hypot(*e_pos) <= wp.tolerance_m and math.hypot(*e_rot) <= wp.tolerance_rad:
            if wp.gripper is not Gripper.HOLD:
                self._gripper = wp.gripper
            self._dwell_until = now_s + wp.dwell_s
            return OperatorCommand(timestamp_s=now_s, enable=False, gripper=self._gripper, source=self.name)
        # plain floats (n = 6): cheaper than numpy here, and OperatorCommand takes a float tuple without a copy
        full_m, full_rad = self.config.full_stick_at_m, self.config.full_stick_at_rad
        stick = [v / full_m for v in e_pos] + [v / full_rad for v in e_rot]
        peak = max(map(abs, stick))
        if peak > 1.0:
            stick = [v / peak for v in stick]
        return OperatorCommand(timestamp_s=now_s, enable=True, twist=tuple(stick), frame=Frame.BASE,
                               gripper=self._gripper, speed_scale=wp.speed_scale, source=self.name)

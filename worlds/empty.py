"""The empty world: floor, base and arm. The scripted plan is a tour of offsets from the tool's home pose."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from app.core.observation import Waypoint
from worlds.base import TaskStatus, World, WorldPlugin

if TYPE_CHECKING:
    from app.robot.physics import Sim
    from app.robot.robot_model import Pose

# Offsets [m] from the home tool position, with a rotation [rad] about world z, x, then back home.
TOUR: tuple[tuple[str, tuple[float, float, float], tuple[float, float, float]], ...] = (
    ("right", (0.25, 0.0, 0.0), (0.0, 0.0, 0.0)),
    ("up", (0.25, 0.0, 0.20), (0.0, 0.0, 0.0)),
    ("in", (0.0, -0.20, 0.20), (0.0, 0.0, 0.0)),
    ("yaw", (0.0, -0.20, 0.20), (0.0, 0.0, 0.35)),
    ("pitch", (0.0, -0.10, 0.0), (0.30, 0.0, 0.0)),
    ("home", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
)


class EmptyWorld(World):
    """Nothing but the floor: progress is the fraction of the tour's waypoints the tool has passed."""

    name = "empty"

    def build(self, sim: Sim) -> None:
        self._reached = 0

    def reset(self, seed: int) -> None:
        self._reached = 0

    def status(self, sim: Sim) -> TaskStatus:
        return TaskStatus(progress=0.0, success=False, phase="free")

    def plan(self, tool_home: Pose) -> list[Waypoint]:
        import pinocchio as pin  # here, not at the top: this module is also the light plugin entry (--help)

        out = []
        for label, offset, rotvec in TOUR:
            rot = pin.exp3(np.array(rotvec)) @ tool_home.rotation
            out.append(Waypoint(position=tool_home.position + np.array(offset), rotation=rot, label=label,
                                tolerance_m=0.01, tolerance_rad=0.02, dwell_s=0.2))
        return out


PLUGIN = WorldPlugin(name="empty", summary="floor, base and arm; a tour of offsets from home",
                     create=lambda config: EmptyWorld())

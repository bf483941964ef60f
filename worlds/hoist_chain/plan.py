"""The scripted operator's plan for the hoist chain: turn the bottom link 180 degrees in three grasps.

The arm turns its tool at most about +/-60 degrees about the vertical at one place, so each grasp turns the link
by at most 90 degrees with the tool yaw kept within +/-45 degrees of home; in between, the link is let go above
the plates and the crane's float lowers it onto them crosswise (parked). A side bar can be grasped two ways:
"inline" (tool along the link's plane, from outside the ring; fingers close across the bar's thickness) or
"across" (tool normal to the plane, one finger inside the ring). With the link's plane at yaw a, those need tool
yaw a or a + 180 (inline) and a +/- 90 (across), so some grasp always has a tool yaw within +/-45 degrees:

1. inline on the near bar at a = 0 (tool yaw 0): lift, turn to a = 45 (yaw 45), let go;
2. across on the same bar at a = 45 (yaw -45): lift, turn to a = 135 (yaw 45), let go;
3. inline on the other bar at a = 135 (yaw -45): lift, turn to a = 180 (yaw 0), lower into the slot, let go.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from app.core.command import Gripper
from app.core.observation import Waypoint
from app.robot.robot_model import Pose
from worlds.hoist_chain.chain import LinkGeometry

FINGER_HALF_HEIGHT_M = 0.05  # [m] the fingers' half height (urdf/generate.py)
FINGER_MARGIN_M = 0.02  # [m] fingers above the plates' top when the link is seated
STANDOFF_M = 0.25  # [m] approach and retreat distance along the tool axis
VIA_M = 0.30  # [m] distance in front of the chain axis of the via point between grasps
CARRY_LIFT_M = 0.04  # [m] link bottom above the plates' top while turning
STEP_RAD = math.radians(22.5)  # [rad] largest turn between rotation waypoints
CLOSE_DWELL_S = 1.1  # [s] fingers from fully open (0.10 m travel) to a 0.06 m bar at 0.1 m/s, plus grasp ticks
OPEN_DWELL_S = 0.4  # [s]
# Holding the link against the crane's centring spring and the swivel's friction, an actuator without integral
# action sags a little: waypoints under load accept that.
LOADED_TOL_M = 0.015  # [m]
LOADED_TOL_RAD = 0.04  # [rad]


@dataclass(frozen=True)
class Grasp:
    """One grasp of the plan: the bar (side -1: at -u, the near bar at link yaw 0; +1 the other), the tool's yaw
    relative to the link's [rad], link yaw before and after [rad], and the tool heights [m] at the grasp and at
    the let-go (None: at the carry height; the crane lowers the link onto the plates)."""

    side: int
    tool_offset: float
    yaw_from: float
    yaw_to: float
    grasp_z: float
    release_z: float | None  # None: let go where it was turned, above the plates


def _rotz(angle: float) -> np.ndarray:
    return pin.exp3(np.array([0.0, 0.0, angle]))


def _in_plane(yaw: float) -> np.ndarray:
    """The link plane's horizontal direction (the link's local y) at link yaw ``yaw`` [rad], shape (3,)."""
    return _rotz(yaw) @ np.array([0.0, 1.0, 0.0])


def rotation_plan(tool_home: Pose, centre: np.ndarray, yaw0: float, geometry: LinkGeometry, plate_top_z: float,
                  seat_depth_m: float) -> list[Waypoint]:
    """Waypoints turning the link seated at ``centre`` [m] (3,), yaw ``yaw0`` [rad], by +180 degrees."""
    grip_above_bottom = seat_depth_m + FINGER_MARGIN_M + FINGER_HALF_HEIGHT_M
    seated = plate_top_z - seat_depth_m + grip_above_bottom
    rest = seated + seat_depth_m  # tool height gripping the link resting crosswise on the plates
    carry = rest + CARRY_LIFT_M
    q = math.pi / 4
    grasps = [Grasp(-1, 0.0, yaw0, yaw0 + q, seated, None),  # inline, near bar
              Grasp(-1, -2 * q, yaw0 + q, yaw0 + 3 * q, rest, None),  # across, same bar
              Grasp(1, 4 * q, yaw0 + 3 * q, yaw0 + 4 * q, rest, seated)]  # inline, other bar
    bar = geometry.side_offset_m
    axis = np.array([centre[0], centre[1], 0.0])
    tool_y = tool_home.rotation[:, 1]  # the tool's pointing axis at home (world)
    home_yaw = math.atan2(-tool_y[0], tool_y[1])
    out: list[Waypoint] = []

    def pose(link_yaw: float, g: Grasp, z: float, back: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Tool pose gripping ``g``'s bar at link yaw ``link_yaw``, ``back`` [m] behind it along the tool axis."""
        psi = link_yaw + g.tool_offset - home_yaw
        rot = _rotz(math.atan2(math.sin(psi), math.cos(psi))) @ tool_home.rotation
        position = axis + g.side * bar * _in_plane(link_yaw) - back * rot[:, 1]
        position[2] = z
        return position, rot

    for n, g in enumerate(grasps):
        label = f"grasp{n + 1}"
        p, r = pose(g.yaw_from, g, g.grasp_z, STANDOFF_M)
        via = axis - VIA_M * _in_plane(yaw0)
        via[2] = g.grasp_z
        out.append(Waypoint(via, r, Gripper.OPEN, tolerance_m=0.05, tolerance_rad=0.15, label=f"{label} via"))
        out.append(Waypoint(p, r, label=f"{label} approach", tolerance_m=0.01, tolerance_rad=0.02))
        p, r = pose(g.yaw_from, g, g.grasp_z)
        out.append(Waypoint(p, r, Gripper.CLOSE, CLOSE_DWELL_S, 0.005, 0.015, 1.0, f"{label} close"))
        p, r = pose(g.yaw_from, g, carry)
        out.append(Waypoint(p, r, tolerance_m=LOADED_TOL_M, tolerance_rad=LOADED_TOL_RAD, label=f"{label} lift"))
        steps = max(1, math.ceil(abs(g.yaw_to - g.yaw_from) / STEP_RAD - 1e-9))
        for k in range(1, steps + 1):
            yaw = g.yaw_from + (g.yaw_to - g.yaw_from) * k / steps
            p, r = pose(yaw, g, carry)
            last = k == steps
            out.append(Waypoint(p, r, tolerance_m=LOADED_TOL_M if last else 0.03,
                                tolerance_rad=LOADED_TOL_RAD if last else 0.08,
                                label=f"{label} turn {math.degrees(yaw - yaw0):.0f}"))
        let_go_z = carry if g.release_z is None else g.release_z
        if g.release_z is not None:
            p, r = pose(g.yaw_to, g, let_go_z)
            out.append(Waypoint(p, r, tolerance_m=LOADED_TOL_M, tolerance_rad=LOADED_TOL_RAD, speed_scale=0.5,
                                label=f"{label} lower"))
        out.append(Waypoint(p, r, Gripper.OPEN, OPEN_DWELL_S, 0.03, 0.08, label=f"{label} open"))
        p, r = pose(g.yaw_to, g, let_go_z, STANDOFF_M)
        out.append(Waypoint(p, r, tolerance_m=0.02, tolerance_rad=0.05, label=f"{label} retreat"))
    return out

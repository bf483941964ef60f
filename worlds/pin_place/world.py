"""The pin placement world (``--world pin_place``): pick up a 6-inch drag pin and insert it through a double clevis.

Layout (world frame, +y forward from the arm): a platform to the arm's right carries the pin lying along +y in
two low chocks on a cradle under its front part (its tail overhangs, free for the fingers). Ahead, a vertical
wall carries a double clevis: two parallel plates (regular 12-gons with coaxial 12-gon holes, axis along +y at
``HOLE_AXIS``) ``plate_gap_m`` apart, held off the wall by two webs. The holes' flats are
``hole_clearance_m / 2`` from a centred pin all round. The pin is a steel capsule (a cylinder with
hemispherical ends, ``pin_length_m`` overall): its round nose is the lead-in a real pin's chamfer gives, and
Bullet's capsule contacts cost a third of a cylinder's.

Task: grasp the pin, align it with the holes, push it through both plates, let go. Success (``placed`` and
``status``): the pin's full-diameter part passes through both plates, its axis within ``angle_tol_deg`` of the
hole axis and within ``offset_tol_m`` of it at both outer plate faces, and the arm has not touched the pin for
``settle_s`` since letting go (it stays there after release).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pybullet

from app.core.aids import GuideAxis, KeepOutPlane, KeepOutZone, ProximityDistances
from app.core.command import Gripper
from app.core.observation import Waypoint
from app.robot.physics import Sim
from app.robot.robot_model import Pose
from worlds.base import TaskStatus, World, WorldBody
from worlds.pin_place.config import PLATE_APOTHEM_M, PinConfig
from worlds.primitives import STEEL_KG_M3, Shape, create_body, holed_plate, quat_about, transformed

HOLE_AXIS = (1.322, 1.25)  # [m] (x, z) of the clevis hole axis, straight ahead of the tool's home position
FRONT_Y = 1.95  # [m] front face of the front plate
WALL_STANDOFF_M = 0.20  # [m] back plate to wall face
PIN_START = (1.80, 1.35)  # [m] (x, y of the tail) of the pin on the platform
PLATFORM_TOP_Z = 0.70  # [m]
CRADLE_H_M = 0.06  # [m] the block the pin rests on; the fingers reach below the pin's axis beside it
CRADLE_START_M = 0.25  # [m] the cradle starts this far ahead of the pin's tail (clear of the fingertips)
GRASP_FROM_TAIL_M = 0.13  # [m] tool frame ahead of the pin's tail when gripped (tail 3 cm ahead of the palm)
START_JITTER_M = 0.015  # [m] the seed moves the pin along the platform by up to this
HOLE_SIDES = 12  # flats of the polygonal holes (and plates)
STEEL_RGBA = (0.45, 0.47, 0.5, 1.0)
PIN_RGBA = (0.75, 0.75, 0.78, 1.0)
ALONG_Y = quat_about((1, 0, 0), -math.pi / 2)  # local z -> world y
TOUCH_M = 0.001  # [m] contact points at most this far apart count as touching
SOLVER_ITERATIONS = 20  # Bullet solver iterations (PyBullet's 50 cost 20 % more here and change nothing)


def pin_mass_kg(c: PinConfig) -> float:
    """Solid steel pin [kg]."""
    return STEEL_KG_M3 * pin_shapes(c)[0].volume()


def pin_shapes(c: PinConfig) -> list[Shape]:
    """The pin along its local z, centred: a capsule, ``pin_length_m`` overall (module docstring)."""
    r = c.pin_diameter_m / 2
    return [Shape("capsule", (r, c.pin_length_m - 2 * r), rgba=PIN_RGBA)]


@dataclass(frozen=True)
class Insertion:
    """How the pin sits in the clevis, measured on its full-diameter (cylindrical) part: depth of its front end
    past the front plate's face [m], its rear end ahead of that face [m] (> 0 outside), plates it passes fully
    through, axis angle [deg] and largest axis offset at the two outer plate faces [m] from the hole axis."""

    depth_m: float
    tail_out_m: float
    plates_through: int
    misalignment_deg: float
    offset_m: float


class PinPlaceWorld(World):
    """The pin placement task (module docstring)."""

    name = "pin_place"

    def __init__(self, config: PinConfig | None = None) -> None:
        self.config = c = config or PinConfig()
        self.plates_y = (FRONT_Y, FRONT_Y + c.plate_thickness_m + c.plate_gap_m)  # front faces [m]
        self.back_face_y = self.plates_y[1] + c.plate_thickness_m
        self.wall_y = self.back_face_y + WALL_STANDOFF_M
        self.pin_shapes = pin_shapes(c)
        self.rest_z = PLATFORM_TOP_Z + CRADLE_H_M + c.pin_diameter_m / 2
        self._last_touch_s = 0.0
        self._touched_ever = False

    def _static_shapes(self) -> dict[str, list[Shape]]:
        c = self.config
        hx, hz = HOLE_AXIS
        hole = (c.pin_diameter_m + c.hole_clearance_m) / 2
        plate = holed_plate(PLATE_APOTHEM_M, hole, c.plate_thickness_m, HOLE_SIDES, STEEL_RGBA)
        front, back = (transformed(plate, (hx, y + c.plate_thickness_m / 2, hz), ALONG_Y) for y in self.plates_y)
        web_half_y = (self.wall_y - FRONT_Y) / 2
        webs = [Shape("box", (0.02, web_half_y, PLATE_APOTHEM_M), (hx + sign * (PLATE_APOTHEM_M + 0.02),
                      FRONT_Y + web_half_y, hz), rgba=STEEL_RGBA) for sign in (-1, 1)]
        wall_h = hz + 0.6
        wall = [Shape("box", (0.8, 0.1, wall_h / 2), (hx, self.wall_y + 0.1, wall_h / 2), rgba=(0.35, 0.38, 0.42, 1))]
        px, tail = PIN_START
        half_len = c.pin_length_m / 2 + 0.05
        r = c.pin_diameter_m / 2
        chock_h = 0.015
        chock_x = math.sqrt(r * r - (r - chock_h) ** 2) + 0.001  # touches the pin just above the cradle
        rear = tail - START_JITTER_M - 0.015
        platform = [Shape("box", (0.25, half_len, PLATFORM_TOP_Z / 2), (px, rear + half_len, PLATFORM_TOP_Z / 2),
                          rgba=(0.3, 0.3, 0.3, 1))]
        cradle_y = (tail + CRADLE_START_M, tail + c.pin_length_m - 0.02)  # [m] under the pin's front part only
        half_cradle = (cradle_y[1] - cradle_y[0]) / 2
        mid = (cradle_y[0] + cradle_y[1]) / 2
        platform.append(Shape("box", (0.08, half_cradle, CRADLE_H_M / 2), (px, mid, PLATFORM_TOP_Z + CRADLE_H_M / 2),
                              rgba=(0.25, 0.25, 0.25, 1)))
        platform += [Shape("box", (0.015, half_cradle, chock_h / 2), (px + s * (chock_x + 0.015), mid,
                           PLATFORM_TOP_Z + CRADLE_H_M + chock_h / 2), rgba=(0.2, 0.2, 0.2, 1)) for s in (-1, 1)]
        return {"clevis/front_plate": front, "clevis/back_plate": back, "clevis/webs": webs, "wall": wall,
                "platform": platform}

    def build(self, sim: Sim) -> None:
        self.client, self.arm_id = sim.client, sim.arm_id
        self.static = {name: (create_body(sim.client, shapes, 0.0, (0, 0, 0), friction=0.3), shapes)
                       for name, shapes in self._static_shapes().items()}
        self.pin = create_body(sim.client, self.pin_shapes, pin_mass_kg(self.config), (0, 0, 1), ALONG_Y, friction=0.3)
        # solve only touching contacts: in a hole with millimetres of clearance every flat is within Bullet's
        # 2 cm contact margin, and solving those idle points cost as much as the rest of the world
        sim.client.changeDynamics(self.pin, -1, contactProcessingThreshold=0.0)
        sim.client.setPhysicsEngineParameter(numSolverIterations=SOLVER_ITERATIONS)

    def reset(self, seed: int) -> None:
        rng = np.random.default_rng(seed)
        self.start_tail_y = PIN_START[1] + float(rng.uniform(-START_JITTER_M, START_JITTER_M))  # [m] this run
        centre = (PIN_START[0], self.start_tail_y + self.config.pin_length_m / 2, self.rest_z)
        self.client.resetBasePositionAndOrientation(self.pin, centre, ALONG_Y)
        self.client.resetBaseVelocity(self.pin, [0, 0, 0], [0, 0, 0])
        self._last_touch_s, self._touched_ever = 0.0, False

    def insertion(self, position: Sequence[float], quaternion: Sequence[float]) -> Insertion:
        """Where a pin at (centre [m] (3,), xyzw quaternion (4,)) sits relative to the clevis."""
        c = self.config
        rot = pybullet.getMatrixFromQuaternion(quaternion)  # row-major (9,): the pin's axis is column 2
        ax, ay, az = rot[2], rot[5], rot[8]
        if not ay >= 0:  # pointing into the wall (plain floats: a handful of numbers every tick)
            ax, ay, az = -ax, -ay, -az
        half = c.pin_length_m / 2 - c.pin_diameter_m / 2  # the full-diameter (cylindrical) part
        px, py, pz = position
        tip_y, tail_y = py + ay * half, py - ay * half
        plates = sum(tip_y >= y + c.plate_thickness_m and tail_y <= y for y in self.plates_y)
        offsets = []
        for y in (self.plates_y[0], self.back_face_y):  # where the pin's axis crosses the outer plate faces
            along, run = y - py, max(ay, 1e-9)
            x, z = px + ax * along / run, pz + az * along / run
            offsets.append(math.hypot(x - HOLE_AXIS[0], z - HOLE_AXIS[1]))
        angle = math.degrees(math.acos(min(1.0, ay)))
        return Insertion(float(tip_y - FRONT_Y), float(FRONT_Y - tail_y), int(plates), angle, float(max(offsets)))

    def placed(self, ins: Insertion) -> bool:
        """Through both plates, its axis within the angle and offset tolerances of the hole axis."""
        c = self.config
        return bool(ins.plates_through == 2 and ins.misalignment_deg <= c.angle_tol_deg
                    and ins.offset_m <= c.offset_tol_m)

    def status(self, sim: Sim) -> TaskStatus:
        c = self.config
        position, quat = pybullet.getBasePositionAndOrientation(self.pin, physicsClientId=self.client._client)
        ins = self.insertion(position, quat)
        pin = self.pin  # the arm's contact points of this step (queried once), those with the pin
        if any(p[2] == pin and p[8] <= TOUCH_M for p in sim.arm_contact_points()):
            self._last_touch_s, self._touched_ever = sim.time_s, True
        through = self.placed(ins)
        released = self._touched_ever and sim.time_s - self._last_touch_s >= c.settle_s
        lifted = position[2] > self.rest_z + 0.02
        success = bool(through and released)
        phase = ("done" if success else "inserted" if through else "entering" if ins.depth_m > 0
                 else "carried" if lifted else "on platform")
        progress = {"on platform": 0.0, "carried": 0.25, "entering": 0.5, "inserted": 0.9, "done": 1.0}[phase]
        if phase == "entering":
            progress += 0.4 * min(1.0, ins.depth_m / (self.back_face_y - FRONT_Y))
        details = {"insertion_depth_m": ins.depth_m, "misalignment_deg": ins.misalignment_deg,
                   "axis_offset_m": ins.offset_m, "plates_through": float(ins.plates_through),
                   "pin_height_m": float(position[2])}
        return TaskStatus(progress=progress, success=success, phase=phase, details=details)

    def plan(self, tool_home: Pose) -> list[Waypoint]:
        c = self.config
        rot = tool_home.rotation
        grasp = np.array([PIN_START[0], self.start_tail_y + GRASP_FROM_TAIL_M, self.rest_z])
        tool_from_tip = c.pin_length_m - GRASP_FROM_TAIL_M  # [m] tip ahead of the tool when gripped
        hx, hz = HOLE_AXIS

        def at_tip(tip_y: float) -> np.ndarray:
            return np.array([hx, tip_y - tool_from_tip, hz])

        final_tip = self.back_face_y + 0.10  # the round nose clear of the back plate
        return [
            Waypoint(grasp + np.array([0, 0, 0.20]), rot, Gripper.OPEN, 0.0, 0.02, 0.05, label="above pin"),
            Waypoint(grasp, rot, tolerance_m=0.0015, speed_scale=0.5, label="descend"),
            Waypoint(grasp, rot, Gripper.CLOSE, 0.8, 0.01, 0.05, label="close"),
            Waypoint(grasp + np.array([0, 0, 0.15]), rot, tolerance_m=0.01, tolerance_rad=0.02, label="lift"),
            Waypoint(at_tip(FRONT_Y - 0.15), rot, tolerance_m=0.01, tolerance_rad=0.02, label="to clevis"),
            Waypoint(at_tip(FRONT_Y - 0.03), rot, dwell_s=0.2, tolerance_m=0.0015, tolerance_rad=0.004,
                     speed_scale=0.4, label="align"),
            Waypoint(at_tip(final_tip), rot, tolerance_m=0.005, tolerance_rad=0.04, speed_scale=0.25,
                     label="insert"),  # the holes steer the pin (and so the tool) by up to their clearance
            Waypoint(at_tip(final_tip), rot, Gripper.OPEN, 0.3, 0.02, 0.05, label="let go"),
            Waypoint(at_tip(final_tip) - np.array([0, 0.15, 0]), rot, dwell_s=c.settle_s + 0.3, tolerance_m=0.01,
                     tolerance_rad=0.05, label="retreat"),
        ]

    def bodies(self) -> list[WorldBody]:
        out = [WorldBody(name, body, -1, tuple(shapes), static=True) for name, (body, shapes) in self.static.items()]
        return [*out, WorldBody("pin", self.pin, -1, tuple(self.pin_shapes), graspable=True)]

    # -- operator aids (docs/operator-aids.md) --------------------------------------------------------------
    def keep_out(self) -> tuple[KeepOutZone, ...]:
        """The floor and the wall's face (the pin's nose stops 0.10 m short of it when placed)."""
        return (*super().keep_out(), KeepOutPlane("wall", (0.0, self.wall_y, 0.0), (0.0, -1.0, 0.0)))

    def guide(self) -> GuideAxis:
        """The holes' axis, for the tool point: the gripped pin's tip runs 0.47 m ahead of it, so the region
        reaches from the tip 0.25 m before the front plate to the tool point at the mouth, 4 cm around the axis."""
        tool_from_tip = self.config.pin_length_m - GRASP_FROM_TAIL_M  # [m]
        hx, hz = HOLE_AXIS
        return GuideAxis("clevis holes", (hx, FRONT_Y, hz), (0.0, 1.0, 0.0), capture_radius_m=0.04,
                         start_m=-(tool_from_tip + 0.25), end_m=0.0)

    def proximity(self) -> ProximityDistances:
        """Slow down from 0.15 m, stop 2 cm from the wall and the floor (the placed pin's nose ends 0.10 m from
        the wall); the clevis (the fixture steers the pin into it) and the platform (the gripper reaches around
        the pin on it) are not watched."""
        return ProximityDistances(slow_down_m=0.15, stop_m=0.02, ignore=("clevis", "platform"))


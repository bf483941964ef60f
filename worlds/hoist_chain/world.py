"""The hoist chain world (``--world hoist_chain``): rotate a lower hoist chain's bottom link 180 degrees.

Layout: a trunnion wall 0.25 m behind the chain axis carries a clevis, two vertical plates projecting from the
wall with a ``slot`` between them (bar diameter + 2 x ``slot_clearance_m``) and a slot floor. The chain
(``ChainConfig``) hangs from a crane hook; its bottom link (plane along the slot, red-marked side bar) is seated
``seat_depth_m`` deep in the slot. The crane carries the chain: its hoist holds the hook with the chain's
weight (a load-holding winch in float mode) plus a soft centring spring-damper (``crane_stiffness_n_m``,
critically damped), so lifting the link out of the slot lifts the whole chain against that spring only, and a
link let go crosswise on the plates stays hanging upright from its neighbour instead of toppling.

Task: lift the bottom link out of the slot, turn it 180 degrees about the chain axis, lower it back in and let
go. The arm's wrist cannot turn the tool 180 degrees, so the scripted plan turns it in three grasps (45, 90 and
45 degrees), parking the link crosswise on the plates between grasps. Success (see :mod:`.task`): the link is
seated (lowest point at least ``min_depth_m`` below the plates' top, centred in the slot, plane within
``rotation_tol_deg`` of the slot), its accumulated rotation is 180 +/- ``rotation_tol_deg`` degrees, and
nothing of the arm has touched the chain for ``settle_s``.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet

from app.core.observation import Waypoint
from app.robot.physics import Sim
from app.robot.robot_model import Pose
from worlds.base import TaskStatus, World, WorldBody
from worlds.hoist_chain.chain import ChainLayout, ChainModel
from worlds.hoist_chain.config import ChainConfig
from worlds.hoist_chain.models import CHAIN_MODELS
from worlds.hoist_chain.plan import rotation_plan
from worlds.hoist_chain.task import ChainTask
from worlds.primitives import Shape, create_body

AXIS_XY = (1.322, 1.85)  # [m] chain axis (world x, y): 0.31 m ahead of the tool's home position
BOTTOM_CENTRE_Z = 1.10  # [m] height of the seated bottom link's centre
WALL_OFFSET_M = 0.25  # [m] wall face behind the chain axis (+y)
PLATE_THICKNESS_M = 0.05  # [m]
STEEL_RGBA = (0.45, 0.47, 0.5, 1.0)
WALL_RGBA = (0.35, 0.38, 0.42, 1.0)
GRAVITY = 9.81  # [m/s^2]


class HoistChainWorld(World):
    """The hoist chain rotation task (module docstring)."""

    name = "hoist_chain"

    def __init__(self, config: ChainConfig | None = None) -> None:
        self.config = config or ChainConfig()
        c = self.config
        self.geometry = c.link
        self.slot_m = c.link.bar_diameter_m + 2 * c.slot_clearance_m
        bottom_z = BOTTOM_CENTRE_Z - c.link.length_m / 2
        self.plate_top_z = bottom_z + c.seat_depth_m
        self.layout = ChainLayout((AXIS_XY[0], AXIS_XY[1], BOTTOM_CENTRE_Z), c.links,
                                  tuple(((i % 2) * math.pi / 2) for i in range(c.links)))
        self.chain: ChainModel = CHAIN_MODELS[c.model](c.link, c.mass_kg / c.links, c.swivel_friction_nm)
        self.task: ChainTask | None = None

    def _static_shapes(self) -> tuple[list[Shape], list[Shape]]:
        """(clevis, wall) boxes in world coordinates."""
        cx, cy = AXIS_XY
        wall_y = cy + WALL_OFFSET_M
        front_y = cy - 0.18
        height = 0.30
        floor_top = self.plate_top_z - self.config.seat_depth_m - 0.05
        half_y = (wall_y - front_y) / 2
        mid_y = (wall_y + front_y) / 2
        zc = self.plate_top_z - height / 2
        plate_x = self.slot_m / 2 + PLATE_THICKNESS_M / 2
        clevis = [Shape("box", (PLATE_THICKNESS_M / 2, half_y, height / 2), (cx + sign * plate_x, mid_y, zc),
                        rgba=STEEL_RGBA) for sign in (-1, 1)]
        floor_h = floor_top - (self.plate_top_z - height)
        clevis.append(Shape("box", (self.slot_m / 2, half_y, floor_h / 2), (cx, mid_y, floor_top - floor_h / 2),
                            rgba=STEEL_RGBA))
        wall_h = self.plate_top_z + 0.6
        wall = [Shape("box", (0.8, 0.1, wall_h / 2), (cx, wall_y + 0.1, wall_h / 2), rgba=WALL_RGBA)]
        return clevis, wall

    def build(self, sim: Sim) -> None:
        client = sim.client
        client.setPhysicsEngineParameter(numSubSteps=self.config.substeps,
                                         numSolverIterations=self.config.solver_iterations)
        self.clevis_shapes, self.wall_shapes = self._static_shapes()
        self.clevis = create_body(client, self.clevis_shapes, 0.0, (0, 0, 0))
        self.wall = create_body(client, self.wall_shapes, 0.0, (0, 0, 0))
        self.chain.build(client, self.layout)
        self.hanging_kg = self.chain.hanging_mass_kg
        k = self.config.crane_stiffness_n_m
        self._damping = 2.0 * math.sqrt(k * self.hanging_kg)  # [N s/m] critical
        self._weight_n = self.hanging_kg * GRAVITY  # [N] what the hoist holds
        self._hoist = self.chain.hoist_axis
        self.task = ChainTask(self.chain, sim.arm_id, self.plate_top_z, AXIS_XY, self.slot_m, self.config)

    def reset(self, seed: int) -> None:
        rng = np.random.default_rng(seed)
        jitter = math.radians(float(rng.uniform(-2.0, 2.0)))  # [rad] initial yaw of the whole chain
        yaws = tuple(y + jitter for y in self.layout.yaws)
        self.current_layout = ChainLayout(self.layout.bottom_centre, self.layout.count, yaws)
        self.chain.reset(self.current_layout)
        self.task.reset()

    def before_step(self, sim: Sim) -> None:
        body, joint = self._hoist
        cid = sim.client._client  # every physics step: straight to pybullet, not through the client wrapper
        s, v = pybullet.getJointState(body, joint, physicsClientId=cid)[:2]
        force = self._weight_n - self.config.crane_stiffness_n_m * s - self._damping * v
        pybullet.setJointMotorControl2(body, joint, pybullet.TORQUE_CONTROL, force=force, physicsClientId=cid)

    def status(self, sim: Sim) -> TaskStatus:
        return self.task.status(sim.time_s, sim.arm_contact_points())

    def plan(self, tool_home: Pose) -> list[Waypoint]:
        centre, quat = self.chain.link_poses()[0]
        return rotation_plan(tool_home, centre, self.task.yaw_of(quat), self.geometry, self.plate_top_z,
                             self.config.seat_depth_m)

    def bodies(self) -> list[WorldBody]:
        return [WorldBody("trunnion_wall", self.wall, -1, tuple(self.wall_shapes), static=True),
                WorldBody("clevis", self.clevis, -1, tuple(self.clevis_shapes), static=True),
                *self.chain.bodies()]

"""k valve-actuator-coupling drives stepped together: spool lag, transmission, one hydraulic model.

This is the per-physics-step work of the hydraulic backend, kept free of PyBullet so the test rigs
and the arm share it. Joint coordinates are [rad] (revolute) or [m] (prismatic, the gripper).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from app.actuation.hydraulics.couplings import Transmission
from app.actuation.hydraulics.models import MODELS, ActuatorArrays, HydraulicModel
from app.actuation.hydraulics.params import DriveSpec, auto_drive, drive_spec
from app.actuation.hydraulics.supply import Supply, SupplySpec
from app.core.errors import ConfigError
from app.robot.robot_model import RobotModel


def arm_drives(config: dict[str, Any], robot: RobotModel, gripper: bool) -> list[DriveSpec]:
    """Drives of the chain joints (config ``[joints.NAME]`` or auto-sized from the URDF), then the gripper."""
    tables = config.get("joints", {})
    unknown = sorted(set(config.get("user_joints", ())) - set(robot.joint_names))
    if unknown:
        raise ConfigError(f"hydraulics config has [joints.*] tables {unknown} for joints this arm does not have; "
                          f"its joints are: {', '.join(robot.joint_names)}")
    specs = []
    for i, name in enumerate(robot.joint_names):
        travel = None if robot.revolute[i] else float(robot.upper[i] - robot.lower[i])
        table = tables.get(name) or auto_drive(robot.effort_limit[i], robot.velocity_limit[i], travel, config)
        specs.append(drive_spec(name, table, config))
    if gripper:
        specs.append(drive_spec("gripper", config["gripper"], config, extra_keys=("speed_mps",)))
    return specs


class Drives:
    """The hydraulics of k joints.

    Args:
        specs: one drive per joint, in joint order.
        model: hydraulic model name ("simple", "pressure", "full").
        lower, upper: joint ranges (k,) the couplings must cover.
        supply: the shared pump (None: every valve sees a constant P_s, as on the Appendix B rigs).
    """

    def __init__(self, specs: Sequence[DriveSpec], model: str, lower: np.ndarray, upper: np.ndarray,
                 supply: SupplySpec | None = None) -> None:
        self.specs = list(specs)
        self.names = [s.name for s in specs]
        self.arrays = ActuatorArrays.from_specs(specs)
        self.model: HydraulicModel = MODELS.get(model)(self.arrays)
        self.transmission = Transmission(specs, lower, upper)
        self.damping = np.array([s.damping for s in specs])  # [N m s/rad] or [N s/m], at the joint
        self.spool_tau = np.array([s.spool_time_constant_s for s in specs])
        ramp = np.array([s.ramp_time_s for s in specs])
        self.spool_rate = np.where(ramp > 0, 1.0 / np.where(ramp > 0, ramp, 1.0), np.inf)  # [1/s] slew limit
        self._ramped = bool(np.any(ramp > 0))
        self.spool = np.zeros(len(specs))  # present spool positions (k,), normalised
        self._damped = bool(np.any(self.damping))
        self._damping = self.damping.tolist()
        self._linked = bool(self.transmission.linked.size)  # some ratio follows the joint angle
        self.ratio = self.transmission.ratios(np.zeros(len(specs)))
        self._lag_dt = -1.0
        self._lag = np.ones(len(specs))
        self.supply = None if supply is None else Supply(supply, self.arrays.flow_gain)

    def hold_pressure(self, q: np.ndarray, torque: np.ndarray) -> np.ndarray:
        """Load pressures [Pa] (k,) that balance joint efforts ``torque`` (k,) at joint coordinates ``q``."""
        return torque / (self.transmission.ratios(q) * self.arrays.area)

    def reset(self, q: np.ndarray, torque: np.ndarray) -> None:
        """Closed valves holding joint efforts ``torque`` (k,) [N m or N] at rest at ``q`` (k,)."""
        self.spool = np.zeros(len(self.specs))
        self.ratio = self.transmission.ratios(q)
        self.model.reset(self.hold_pressure(q, torque))
        if self.supply is not None:
            self.supply.reset()
            self.model.set_supply(self.supply.pressure)

    def lag(self, dt_s: float) -> np.ndarray:
        """Spool filter factors (k,) of the first-order valve lag over ``dt_s`` [s]."""
        if dt_s != self._lag_dt:
            self._lag = np.array([1.0 - math.exp(-dt_s / t) if t > 0 else 1.0 for t in self.spool_tau])
            self._ramp_limit = self.spool_rate * dt_s  # largest spool move per call
            self._lag_dt = dt_s
        return self._lag

    def set_command(self, command: np.ndarray, dt_s: float) -> None:
        """New valve command (k,) in [-1, 1]; the spools move towards it through their lag over ``dt_s`` [s],
        no faster than the amplifier ramp allows."""
        move = self.lag(dt_s) * (command - self.spool)
        if self._ramped:
            limit = self._ramp_limit
            move = np.minimum(np.maximum(move, -limit), limit)
        self.spool = self.spool + move
        self.model.set_spool(self.spool)

    def step(self, q: np.ndarray, qd: np.ndarray, dt_s: float) -> np.ndarray:
        """Advance the oil by ``dt_s`` [s] at the new joint state (k,); return joint efforts (k,).

        For a kinematic model the result is the imposed joint speed (k,) instead (see ``kinematic``).
        """
        return np.array(self.advance(q, np.asarray(qd, dtype=float).tolist(), dt_s))

    def advance(self, q: np.ndarray | None, qd: list[float], dt_s: float) -> list[float]:
        """``step`` on plain floats (the arm's per-physics-step path): joint speeds ``qd`` (k,) -> joint efforts
        (k,) (or imposed speeds); the joint coordinates ``q`` (k,) are read only by cylinder linkages (else None
        will do)."""
        model, supply = self.model, self.supply
        if self._linked:
            self.ratio = self.transmission.ratios(np.asarray(q, dtype=float))
        ratio = self.ratio.tolist()
        if supply is not None:
            if model.supply_dependent:
                model.set_supply(supply.step(model.spool.tolist(), model.pressure.tolist(), dt_s))
            else:  # the model's flows do not depend on P_s: the pump only reports their demand
                supply.demand = float(np.abs(model.flow).sum())
        if model.kinematic:
            return (model.imposed_speed() / self.ratio).tolist()
        forces = model.advance([j * v for j, v in zip(ratio, qd, strict=True)], dt_s)
        if self._damped:
            return [j * f - b * v for j, f, b, v in zip(ratio, forces, self._damping, qd, strict=True)]
        return [j * f for j, f in zip(ratio, forces, strict=True)]

    @property
    def kinematic(self) -> bool:
        """True when the model imposes speeds (simple) rather than forces."""
        return self.model.kinematic

    def spool_for(self, qd: np.ndarray, load: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Unclipped spools (k,) for joint speeds ``qd`` (k,) against joint efforts ``load`` (k,) at ``q``."""
        j = self.transmission.ratios(q)
        return self.model.spool_for(j * qd, load / (j * self.arrays.area))

    def capacity(self, q: np.ndarray) -> np.ndarray:
        """Static joint effort at supply pressure (k,) [N m or N] at joint coordinates ``q``."""
        return np.abs(self.transmission.ratios(q)) * self.arrays.area * self.arrays.supply

    def no_load_speed(self, q: np.ndarray) -> np.ndarray:
        """Joint speed at full spool and no load (k,) [rad/s or m/s] at ``q``."""
        return self.arrays.flow_gain / (np.abs(self.transmission.ratios(q)) * self.arrays.area)

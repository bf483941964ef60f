"""Hydraulic actuators (``--actuators hydraulic``): valves, oil and joint controllers between loop and PyBullet.

Per physics step (``before_step``): a control sample when one is due (every ``1 / control_hz`` [s]):
encoder readings -> angle and speed estimate -> RNEA load (pinocchio) -> controller -> valve signals
-> spools through the valve lag and amplifier ramp; then, every step, the hydraulic model at the PyBullet
joint speeds and the actuator efforts applied as joint torques (``Sim.set_full_torques``; the default
motors are off). The gripper's valve drives one cylinder on the mean finger travel whose force is shared
by both fingers. Valve signals follow the seed (F.1.3): s in [0, 1], 0.5 closed, spool = 2 s - 1; order:
the chain joints, then the gripper (eight on the hmm arm).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pybullet

from app.actuation.actuators.base import Actuator, JointCommand
from app.actuation.actuators.config import HydraulicConfig
from app.actuation.controllers import CONTROLLERS, ControlInput, make_controller
from app.actuation.encoders import EncoderReader, Encoders
from app.actuation.hydraulics import MODELS, Drives, arm_drives, load_config
from app.core.config import SessionConfig
from app.core.errors import ConfigError
from app.core.settings import resolve_config
from app.robot.physics import Sim

SPEED_MOTOR_EFFORT = 1e7  # [N m] effort bound of the velocity motors that impose the simple model's speeds
OVERLOAD_CHECK_S = 0.01  # [s] period of the overload check (well under its hold time)


class HydraulicActuators(Actuator):
    """Valve-controlled hydraulic drives on every chain joint and the gripper.

    Args:
        controller: joint controller name (``CONTROLLERS``).
        control_hz: controller sampling rate [Hz] (at most the physics rate).
        seed: seed of the encoder jitter.
        config_path: a TOML file merged over app/actuation/hydraulics/defaults.toml (None: the defaults).
        model: hydraulic model name, overriding the config's ``model`` (None: the config's).
    """

    name = "hydraulic"

    def __init__(self, controller: str = "rate", control_hz: float = 1000.0, seed: int = 0,
                 config_path: Path | None = None, model: str | None = None) -> None:
        self.config = load_config(config_path)
        self.model_name = model or self.config["model"]
        MODELS.get(self.model_name)
        CONTROLLERS.get(controller)
        if not control_hz > 0:
            raise ConfigError(f"--control-hz must be > 0 [Hz], got {control_hz!r}")
        self.controller_name, self.control_hz, self.seed = controller, float(control_hz), seed
        self._cmd = JointCommand(qd=np.zeros(0))
        self._events: list[tuple[str, str]] = []

    @classmethod
    def from_session(cls, cfg: SessionConfig) -> HydraulicActuators:
        """Build from a SessionConfig: its controller, control rate, seed and ``actuator_config`` (a
        HydraulicConfig; None: the defaults)."""
        c: HydraulicConfig = resolve_config("actuator backend", cls.name, HydraulicConfig, cfg.actuator_config)
        return cls(cfg.controller, cfg.control_hz, cfg.seed, c.config_path, c.model)

    # -- setup ----------------------------------------------------------------------------------------------
    def attach(self, sim: Sim) -> None:
        robot, cfg = sim.robot, self.config
        if self.control_hz > 1.0 / sim.dt_s + 1e-9:
            raise ConfigError(f"--control-hz {self.control_hz:g} exceeds the physics rate {1.0 / sim.dt_s:g} Hz; "
                              "lower --control-hz or raise --physics-hz")
        n, grip = robot.n, bool(sim.finger_ids)
        self.n, self.k = n, n + int(grip)
        lower, upper = robot.lower.copy(), robot.upper.copy()
        if grip:
            info = sim.client.getJointInfo(sim.arm_id, sim.finger_ids[0])
            lower, upper = np.append(lower, info[8]), np.append(upper, info[9])
        self.drives = Drives(arm_drives(cfg, robot, grip), self.model_name, lower, upper)
        self.names = self.drives.names
        self.lower, self.upper = robot.lower, robot.upper
        # actuator k <- full-model joints: the gripper actuator moves with the fingers' mean travel; forces
        # go back through the transpose (each finger takes an equal share of the gripper force)
        self._to_k = np.zeros((self.k, len(sim.full_ids)))
        self._to_k[np.arange(n), sim.chain_in_full] = 1.0
        if grip:
            self._to_k[n, sim.fingers_in_full] = 1.0 / len(sim.fingers_in_full)
        self._from_k = self._to_k.T.copy()
        self._speeds_from_k = (self._from_k > 0).astype(float)  # imposed speeds: every finger at the gripper's
        self._chain = sim.chain_in_full
        self._finger_mean = self._to_k[n] if grip else np.zeros(len(sim.full_ids))  # (nq,) weights
        self._damping = self.drives.damping[:n]
        self._inv_ratio_area = 1.0 / (self.drives.ratio * self.drives.arrays.area)  # used without linkages
        self._spool_sign = np.sign(self.drives.ratio[:n])
        self.grip_speed = float(cfg["gripper"].get("speed_mps", 0.1)) if grip else 0.0
        enc = cfg["encoders"]
        self.encoders = Encoders(n, np.random.default_rng(self.seed), enc["bits"], enc["zero_tick"],
                                 enc["jitter_lsb_std"], np.asarray(enc.get("offset_ticks", np.zeros(n)), dtype=float))
        self.sample_dt = 1.0 / self.control_hz
        self.reader = EncoderReader(self.encoders, self.sample_dt, enc["velocity_window_s"])
        self.controller = make_controller(self.controller_name, n, cfg["controllers"].get(self.controller_name, {}))
        self.max_lead = float(cfg["reference"]["max_lead_rad"])
        self._inv_speed_cap = 1.0 / (float(cfg["reference"]["speed_limit_ratio"]) * robot.velocity_limit)
        over = cfg["overload"]
        self._over_ratio, self._over_hold = float(over["pressure_ratio"]), float(over["hold_s"])
        self._pin_data = robot.model.createData()
        self._robot = robot
        self._reset_state(sim)

    def _reset_state(self, sim: Sim) -> None:
        n, k = self.n, self.k
        q = self._to_k @ sim.full_state()[0]
        gravity = pin.computeGeneralizedGravity(self._robot.model, self._pin_data, q[:n])
        self.drives.reset(q, np.append(gravity, np.zeros(k - n)))
        self.reader.reset(self.encoders.read(q[:n]))
        self.q_meas, self.qd_meas = self.reader.angle.copy(), np.zeros(n)
        self.q_ref = self.q_meas.copy()
        self.load = gravity
        self.command_spool = np.zeros(k)
        self.controller.reset()
        self._next_sample = sim.time_s
        self._next_check = sim.time_s
        self._over_time = np.zeros(k)
        self._over_latched = np.zeros(k, dtype=bool)
        self.torque = np.zeros(k)
        self._cmd = JointCommand(qd=np.zeros(n))
        self._zeros = np.zeros(n)
        self._speed_k = np.zeros(k)  # joint speed demands (k,) handed to the plant inversion
        self._load_k = np.zeros(k)  # RNEA load efforts (k,), 0 for the gripper
        self._q_k = np.zeros(k)  # measured joint coordinates (k,): encoders, then the gripper travel

    # -- loop interface ---------------------------------------------------------------------------------------
    def command(self, cmd: JointCommand) -> None:
        self._cmd = cmd

    def before_step(self, sim: Sim) -> None:
        q_full, qd_full = sim.full_state()
        if sim.time_s >= self._next_sample - 1e-9:
            self._sample(q_full, sim.time_s)
            self._next_sample += self.sample_dt
        drives = self.drives
        qd = self._to_k @ qd_full
        out = drives.step(self._to_k @ q_full if drives.transmission.linked.size else qd, qd, sim.dt_s)
        if drives.kinematic:
            sim.client.setJointMotorControlArray(sim.arm_id, sim.full_ids, pybullet.VELOCITY_CONTROL,
                                                 targetVelocities=(self._speeds_from_k @ out).tolist(),
                                                 forces=[SPEED_MOTOR_EFFORT] * len(sim.full_ids))
        else:
            self.torque = out
            sim.set_full_torques(self._from_k @ out)

    def _sample(self, q_full: np.ndarray, time_s: float) -> None:
        """One control sample from the true joint angles (full-model order), which only the encoders see."""
        n, dt, cmd, drives = self.n, self.sample_dt, self._cmd, self.drives
        q, qd = self.reader.update(self.encoders.read(q_full[self._chain]))
        self.q_meas, self.qd_meas = q, qd
        self.load = pin.rnea(self._robot.model, self._pin_data, q, qd, self._zeros)
        if cmd.q_target is not None and self.controller.position_reference:
            q_ref, qd_ref = np.minimum(np.maximum(cmd.q_target, self.lower), self.upper), self._zeros
        else:
            qd_ref = cmd.qd if cmd.qd.shape == (n,) else self._zeros
            over = (np.abs(qd_ref) * self._inv_speed_cap).max()
            if over > 1.0:  # keep the direction, stay inside the derated speed limits
                qd_ref = qd_ref / over
            q_ref = self.q_ref
            if self.controller.uses_reference:  # integrate the speed command, near the measured joint
                q_ref = np.minimum(np.maximum(q_ref + qd_ref * dt, q - self.max_lead), q + self.max_lead)
                q_ref = np.minimum(np.maximum(q_ref, self.lower), self.upper)
        self.q_ref = q_ref
        self._load_k[:n] = self.load + self._damping * qd_ref  # the drive's own friction is load, too
        if drives.transmission.linked.size:
            q_k = self._q_k
            q_k[:n] = q
            if self.k > n:
                q_k[n] = self._finger_mean @ q_full
            ratio = drives.transmission.ratios(q_k)
            load_pressure, sign = self._load_k / (ratio * drives.arrays.area), np.sign(ratio[:n])
        else:
            ratio, sign = drives.ratio, self._spool_sign
            load_pressure = self._load_k * self._inv_ratio_area
        if self.k > n:
            self._speed_k[n] = cmd.gripper * self.grip_speed
        spools: list[np.ndarray] = []

        def to_spool(speed: np.ndarray) -> np.ndarray:
            self._speed_k[:n] = speed
            spools.append(drives.model.spool_for(ratio * self._speed_k, load_pressure))
            return spools[-1][:n]

        spool = self.controller.update(ControlInput(q, qd, q_ref, qd_ref, dt, to_spool, sign))
        command = np.empty(self.k)  # a new array each sample: telemetry keeps the old one
        command[:n] = spool
        if self.k > n:
            if not spools:  # bang-bang drives the valves directly; the gripper still needs its inversion
                to_spool(self._zeros)
            command[n] = min(max(float(spools[-1][n]), -1.0), 1.0)
        self.command_spool = command
        drives.set_command(command, dt)
        if time_s >= self._next_check - 1e-9:
            self._check_overload(OVERLOAD_CHECK_S)
            self._next_check += OVERLOAD_CHECK_S

    def _check_overload(self, dt: float) -> None:
        """Raise an "overload" event per actuator whose |P_L| stayed above the threshold for ``hold_s``."""
        model = self.drives.model
        if model.kinematic:
            return
        level = np.abs(model.pressure) / (self._over_ratio * model.c.supply)
        self._over_time = np.where(level > 1.0, self._over_time + dt, 0.0)
        fire = (self._over_time >= self._over_hold) & ~self._over_latched
        for i in np.flatnonzero(fire):
            p, ps = model.pressure[i], model.c.supply[i]
            self._events.append(("overload", f"{self.names[i]}: load pressure {abs(p) / 1e5:.0f} bar exceeds the "
                                 f"{ps / 1e5:.0f} bar supply for {self._over_hold:g} s; the actuator cannot hold its "
                                 "load and the joint sags (reduce the load or raise [supply] pressure_pa)"))
        self._over_latched = (self._over_latched | fire) & (level > 0.9)

    # -- outputs ------------------------------------------------------------------------------------------------
    def valves(self) -> np.ndarray:
        """Valve signals (k,) in [0, 1], 0.5 closed (the seed's convention)."""
        return 0.5 + 0.5 * self.command_spool

    def measured_q(self) -> np.ndarray:
        """Chain joint angles [rad] (n,) as the encoders report them (what the resolver should see)."""
        return self.q_meas.copy()

    def telemetry(self) -> dict[str, np.ndarray]:
        """valves (k,) [-]; hydraulics/pressure P_L (k,) [Pa]; hydraulics/flow Q_L (k,) [m^3/s]; joints/torque
        (n,) [N m]; hydraulics/gripper_force (1,) [N] (with fingers); joints/load_rnea (n,) [N m]; encoders (n,)."""
        model, n = self.drives.model, self.n
        out = {"valves": self.valves(), "hydraulics/pressure": model.pressure.copy(),
               "hydraulics/flow": model.flow.copy(), "joints/torque": self.torque[:n].copy(),
               "joints/load_rnea": np.asarray(self.load, dtype=float).copy(),
               "encoders": self.reader.ticks.astype(float)}
        if self.k > n:
            out["hydraulics/gripper_force"] = self.torque[n:].copy()
        return out

    def drain_events(self) -> list[tuple[str, str]]:
        events, self._events = self._events, []
        return events

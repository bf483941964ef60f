"""Hydraulic actuators (``--actuators hydraulic``): valves, oil and joint controllers between loop and PyBullet.

Per physics step (``before_step``): a control sample when one is due (every ``1 / control_hz`` [s]):
encoder readings -> angle and speed estimate (and, for controllers with ``uses_observer``, the port pressure
transducers -> the joint observer) -> RNEA load (pinocchio) -> controller -> the speed cap -> valve signals
-> spools through the valve lag and amplifier ramp; then, every step, the shared pump's supply node, the
hydraulic model at the PyBullet joint speeds and the actuator efforts applied as joint torques (one
``getJointStates`` and one ``setJointMotorControlArray`` per step, in plain floats; the default motors are off).

Two rules hold for every controller (app/actuation/hydraulics/supply.py and controllers/base.py): the speed
demands go through flow sharing, one factor for all joints when the valves would need more than the pump
gives (a ``pump_saturated`` event); and no spool may ask for more than ``speed_limit_ratio`` of a joint's URDF
speed limit at its present load. The deadband of every controller is at least ``hold_band_lsb`` encoder counts.

The gripper's valve drives one cylinder on the mean finger travel whose force is shared by both fingers.
Valve signals follow the seed (F.1.3): s in [0, 1], 0.5 closed, spool = 2 s - 1; order: the chain joints,
then the gripper (eight on the hmm arm).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pybullet

from app.actuation.actuators.base import Actuator, JointCommand
from app.actuation.actuators.config import HydraulicConfig
from app.actuation.controllers import CONTROLLERS, ControlInput, PlantTerms, StateEstimate, make_controller
from app.actuation.encoders import EncoderReader, Encoders
from app.actuation.hydraulics import MODELS, Drives, arm_drives, load_config
from app.actuation.hydraulics.observer import JointObserver
from app.actuation.hydraulics.supply import SupplySpec, share
from app.actuation.hydraulics.transducers import PressureTransducers, TransducerSpec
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
        supply = SupplySpec.from_config(cfg)
        self.drives = Drives(arm_drives(cfg, robot, grip), self.model_name, lower, upper, supply)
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
        # the per-step path works on plain floats (see before_step): the same maps as index lists
        self._chain_list = sim.chain_in_full.tolist()
        self._finger_list = sim.fingers_in_full.tolist() if grip else []
        self._finger_weight = 1.0 / len(self._finger_list) if grip else 0.0
        self._actuator_of = [(int(np.flatnonzero(self._from_k[j])[0]), float(self._from_k[j].max()))
                             for j in range(len(sim.full_ids))]  # full-model joint -> (actuator, force share)
        self._finger_mean = self._to_k[n] if grip else np.zeros(len(sim.full_ids))  # (nq,) weights
        self._damping = self.drives.damping[:n]
        self.grip_speed = float(cfg["gripper"].get("speed_mps", 0.1)) if grip else 0.0
        enc = cfg["encoders"]
        self.encoders = Encoders(n, np.random.default_rng(self.seed), enc["bits"], enc["zero_tick"],
                                 enc["jitter_lsb_std"], np.asarray(enc.get("offset_ticks", np.zeros(n)), dtype=float))
        self.sample_dt = 1.0 / self.control_hz
        self.reader = EncoderReader(self.encoders, self.sample_dt, enc["velocity_window_s"])
        gains = dict(cfg["controllers"].get(self.controller_name, {}))
        floor = float(cfg["reference"]["hold_band_lsb"]) * self.encoders.lsb_rad
        gains["deadband_rad"] = max(float(gains.get("deadband_rad", 0.0)), floor)
        self.controller = make_controller(self.controller_name, n, gains)
        self.max_lead = float(cfg["reference"]["max_lead_rad"])
        self.speed_cap = float(cfg["reference"]["speed_limit_ratio"]) * robot.velocity_limit  # [rad/s] (n,)
        self._inv_speed_cap = 1.0 / self.speed_cap
        self.share_flow = supply.share_margin * supply.pump_max_flow_m3ps  # [m^3/s] handed to the speed demands
        self.observer = None
        self.invert_at_estimate = bool(cfg["observer"].get("invert_at_estimate", True))
        if self.controller.uses_observer:
            pressure = TransducerSpec.from_table(cfg["pressure_transducers"])
            self.transducers = PressureTransducers(pressure, np.random.default_rng([self.seed, 1]))
            obs = cfg["observer"]
            angle_var = self.encoders.lsb_rad**2 * (1.0 / 12.0 + self.encoders.jitter**2)
            self.observer = JointObserver(self.drives.arrays, self.drives.damping, robot.model, self.sample_dt,
                                          angle_var, pressure.load_pressure_variance, float(obs["torque_noise"]),
                                          float(obs["flow_noise"]), int(obs["substeps"]))
        arrays = self.drives.arrays  # the oil-column constants of the chain joints (see _plant_terms)
        self._stiffness, self._flow_gain = arrays.stiffness[:n].copy(), arrays.flow_gain[:n].copy()
        self._capacitance = np.zeros(n) + (0.0 if self.drives.kinematic else 1.0 / arrays.stiffness[:n])
        self._spool_tau = self.drives.spool_tau[:n].copy()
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
        if self.observer is not None:
            self.observer.reset(self.q_meas, self.drives.model.pressure[:n])
        self.pressure_meas = self.drives.model.pressure.copy()  # the transducers' last P_L (k,) [Pa]
        self.share_scale = 1.0  # flow-sharing factor of the last sample [-]
        self._saturated = False
        self.q_ref = self.q_meas.copy()
        self.load = gravity
        self.command_spool = np.zeros(k)
        self.controller.reset()
        self._next_sample = sim.time_s
        self._next_check = sim.time_s
        self._over_time = np.zeros(k)
        self._over_latched = np.zeros(k, dtype=bool)
        self._torque = [0.0] * k
        self._cmd = JointCommand(qd=np.zeros(n))
        self._zeros = np.zeros(n)
        self._speed_k = np.zeros(k)  # joint speed demands (k,) handed to the plant inversion
        self._load_k = np.zeros(k)  # RNEA load efforts (k,), 0 for the gripper
        self._q_k = np.zeros(k)  # measured joint coordinates (k,): encoders, then the gripper travel
        self._flows = np.zeros(k)  # the speed command's valve flows (k,) [m^3/s], for flow sharing
        cap = np.zeros((2, k))  # the speed caps' two directions (2, k) [rad/s], 0 for the gripper (see _cap)
        cap[0, :n], cap[1, :n] = self.speed_cap, -self.speed_cap
        self._cap_speeds = cap

    # -- loop interface ---------------------------------------------------------------------------------------
    def command(self, cmd: JointCommand) -> None:
        self._cmd = cmd

    def before_step(self, sim: Sim) -> None:
        # one joint-state read per step, in plain floats: the fixed cost of numpy calls on nine joints is most of
        # this step's work, so the maps between joints and actuators are index lists, not matrix products
        states = sim.client.getJointStates(sim.arm_id, sim.full_ids)
        if sim.time_s >= self._next_sample - 1e-9:
            self._sample(np.array([s[0] for s in states]), sim.time_s)
            self._next_sample += self.sample_dt
        drives = self.drives
        qd = [states[j][1] for j in self._chain_list]
        if self._finger_list:
            w = self._finger_weight
            mean = 0.0
            for j in self._finger_list:
                mean += w * states[j][1]
            qd.append(mean)
        q_k = self._to_k @ np.array([s[0] for s in states]) if drives.transmission.linked.size else None
        out = drives.advance(q_k, qd, sim.dt_s)
        if drives.kinematic:
            sim.client.setJointMotorControlArray(sim.arm_id, sim.full_ids, pybullet.VELOCITY_CONTROL,
                                                 targetVelocities=[out[i] for i, _ in self._actuator_of],
                                                 forces=[SPEED_MOTOR_EFFORT] * len(sim.full_ids))
        else:
            self._torque = out
            sim.client.setJointMotorControlArray(sim.arm_id, sim.full_ids, pybullet.TORQUE_CONTROL,
                                                 forces=[out[i] * share for i, share in self._actuator_of])

    @property
    def torque(self) -> np.ndarray:
        """Actuator efforts (k,) [N m, N] of the last step (zeros before the first, and with the simple model)."""
        return np.array(self._torque)

    def _sample(self, q_full: np.ndarray, time_s: float) -> None:
        """One control sample from the true joint angles (full-model order), which only the sensors see."""
        n, dt, cmd, drives = self.n, self.sample_dt, self._cmd, self.drives
        q, qd = self.reader.update(self.encoders.read(q_full[self._chain]))
        self.q_meas, self.qd_meas = q, qd
        q_k = self._q_k
        q_k[:n] = q
        if self.k > n:
            q_k[n] = self._finger_mean @ q_full
        ratio = drives.transmission.ratios(q_k) if drives.transmission.linked.size else drives.ratio
        joint_area = ratio * drives.arrays.area  # [m^3/rad, m^2] (k,) actuator flow per joint speed
        estimate = self._observe(ratio) if self.observer is not None else None
        q_load, qd_load = (q, qd) if estimate is None else (estimate.q, estimate.qd)
        self.load = pin.rnea(self._robot.model, self._pin_data, q_load, qd_load, self._zeros)
        if cmd.q_target is not None and self.controller.position_reference:
            q_ref, qd_ref = np.minimum(np.maximum(cmd.q_target, self.lower), self.upper), self._zeros
        else:
            qd_ref = cmd.qd if cmd.qd.shape == (n,) and np.isfinite(cmd.qd).all() else self._zeros
            over = (np.abs(qd_ref) * self._inv_speed_cap).max()
            if over > 1.0:  # keep the direction, stay inside the derated speed limits
                qd_ref = qd_ref / over
            grip_flow = abs(cmd.gripper * self.grip_speed * drives.arrays.area[n]) if self.k > n else 0.0
            flows = self._flows
            np.multiply(joint_area[:n], qd_ref, out=flows[:n])
            flows[n:] = grip_flow
            scale = share(flows, self.share_flow)
            if scale < 1.0:  # flow sharing: every joint slows by the same factor, the tool keeps its direction
                qd_ref = qd_ref * scale
            q_ref = self.q_ref
            if self.controller.uses_reference:  # integrate the speed command, near the measured joint
                q_now = q_load
                q_ref = np.minimum(np.maximum(q_ref + qd_ref * dt, q_now - self.max_lead), q_now + self.max_lead)
                q_ref = np.minimum(np.maximum(q_ref, self.lower), self.upper)
        self.q_ref = q_ref
        self._load_k[:n] = self.load + self._damping * qd_ref  # the drive's own friction is load, too
        model_pressure = self._load_k / joint_area
        load_pressure = model_pressure
        if estimate is not None and self.invert_at_estimate:  # the valve's flow at the pressure it really sees
            load_pressure = model_pressure.copy()
            load_pressure[:n] = estimate.pressure_pa
        sign = np.sign(ratio[:n])
        if self.k > n:
            self._speed_k[n] = cmd.gripper * self.grip_speed
        spools: list[np.ndarray] = []
        shares: list[float] = []
        pump_flow = drives.supply.spec.pump_max_flow_m3ps
        leak_flow = drives.arrays.leakage * np.abs(load_pressure)  # [m^3/s] (k,)

        def to_spool(speed: np.ndarray) -> np.ndarray:
            self._speed_k[:n] = speed
            shares.append(share(joint_area * self._speed_k + leak_flow, pump_flow))
            spools.append(drives.model.spool_for(ratio * self._speed_k * shares[-1], load_pressure))
            return spools[-1][:n]

        plant = None if estimate is None else self._plant_terms(model_pressure[:n])
        spool = self.controller.update(ControlInput(q, qd, q_ref, qd_ref, dt, to_spool, sign, estimate, plant))
        spool = self._cap(spool, ratio, load_pressure)
        command = np.empty(self.k)  # a new array each sample: telemetry keeps the old one
        command[:n] = spool
        if self.k > n:
            if not spools:  # bang-bang drives the valves directly; the gripper still needs its inversion
                to_spool(self._zeros)
            command[n] = min(max(float(spools[-1][n]), -1.0), 1.0)
        self.command_spool = command
        drives.set_command(command, dt)
        self._flow_sharing(min([scale if cmd.q_target is None else 1.0, *shares]), time_s)
        if time_s >= self._next_check - 1e-9:
            self._check_overload(OVERLOAD_CHECK_S)
            self._next_check += OVERLOAD_CHECK_S

    def _observe(self, ratio: np.ndarray) -> StateEstimate:
        """Read the pressure transducers and advance the observer; its estimate of the chain joints."""
        n, drives, obs = self.n, self.drives, self.observer
        supply = np.full(self.k, drives.supply.pressure)
        if drives.kinematic:  # the simple model has no oil column to observe: the encoders' own estimate
            return StateEstimate(self.q_meas, self.qd_meas, drives.model.pressure[:n].copy())
        self.pressure_meas = self.transducers.read(drives.model.pressure, supply)
        obs.update(self.q_meas, self.pressure_meas[:n], drives.spool[:n], ratio[:n], supply)
        return StateEstimate(obs.q.copy(), obs.qd.copy(), obs.pressure)

    def _plant_terms(self, model_pressure: np.ndarray) -> PlantTerms:
        n, arrays, obs = self.n, self.drives.arrays, self.observer
        inv_inertia = obs.inv_inertia
        joint_area = np.abs(self.drives.ratio[:n]) * arrays.area[:n]
        oil = np.sqrt(joint_area**2 * inv_inertia * self._stiffness)
        return PlantTerms(oil, self._damping * inv_inertia, self._capacitance, self._flow_gain, model_pressure,
                          self._spool_tau)

    def _cap(self, spool: np.ndarray, ratio: np.ndarray, load_pressure: np.ndarray) -> np.ndarray:
        """Spools (n,) limited to those that give at most the derated URDF speed at the present load."""
        n = self.n
        both = self.drives.model.spool_for(ratio * self._cap_speeds, load_pressure)  # (2, k) ...
        high, low = (both[0, :n], both[1, :n]) if both.ndim == 2 else (both[:n], both[:n])  # ... or (k,): the
        # pressure model's spool does not follow the speed
        return np.minimum(np.maximum(spool, np.minimum(low, high)), np.maximum(low, high))

    def _flow_sharing(self, scale: float, time_s: float) -> None:
        """Record the flow-sharing factor; a ``pump_saturated`` event when sharing starts."""
        self.share_scale = scale
        if scale < 1.0 and not self._saturated:
            pump = self.drives.supply.spec.pump_max_flow_m3ps
            self._events.append(("pump_saturated", f"the valves ask for more than the pump's {pump * 6e4:.0f} L/min: "
                                 f"every joint slowed to {scale:.0%} so the tool keeps its direction (command "
                                 "slower, or raise [supply] pump_max_flow_m3ps)"))
        self._saturated = scale < 1.0

    def _check_overload(self, dt: float) -> None:
        """Raise an "overload" event per actuator whose |P_L| stayed above the threshold for ``hold_s``."""
        model = self.drives.model
        if model.kinematic:
            return
        level = np.abs(model.pressure) / (self._over_ratio * model.c.supply)
        above = level > 1.0
        if not above.any() and not self._over_latched.any() and self._over_hold > 0:  # the usual case: none near
            self._over_time = np.zeros(self.k)
            return
        self._over_time = np.where(above, self._over_time + dt, 0.0)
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

    @property
    def command_qd(self) -> np.ndarray:
        """The joint speeds [rad/s] (n,) of the last command (the resolver's, through the safety layer)."""
        return self._cmd.qd

    def measured_q(self) -> np.ndarray:
        """Chain joint angles [rad] (n,) as the controller knows them (what the resolver should see): the
        observer's estimate where the controller has one, else the encoder readings."""
        if self.observer is not None and not self.drives.kinematic:
            return self.observer.q.copy()
        return self.q_meas.copy()

    def telemetry(self) -> dict[str, np.ndarray]:
        """valves (k,) [-]; hydraulics/pressure P_L (k,) [Pa]; hydraulics/flow Q_L (k,) [m^3/s]; hydraulics/supply
        (4,): supply pressure [Pa], pump flow [m^3/s], valve demand [m^3/s], flow-sharing factor [-];
        joints/torque (n,) [N m]; hydraulics/gripper_force (1,) [N] (with fingers); joints/load_rnea (n,) [N m];
        encoders (n,) [ticks]; with the observer: joints/qd_estimate (n,) [rad/s] and
        hydraulics/pressure_measured (k,) [Pa] (the transducers' P_L)."""
        model, n, supply, torque = self.drives.model, self.n, self.drives.supply, self.torque
        out = {"valves": self.valves(), "hydraulics/pressure": model.pressure.copy(),
               "hydraulics/supply": np.array([supply.pressure, supply.pump_flow, supply.demand, self.share_scale]),
               "hydraulics/flow": model.flow.copy(), "joints/torque": torque[:n],
               "joints/load_rnea": np.asarray(self.load, dtype=float).copy(),
               "encoders": self.reader.ticks.astype(float)}
        if self.k > n:
            out["hydraulics/gripper_force"] = torque[n:]
        if self.observer is not None:
            out["joints/qd_estimate"] = self.observer.qd.copy()
            out["hydraulics/pressure_measured"] = self.pressure_meas.copy()
        return out

    def drain_events(self) -> list[tuple[str, str]]:
        events, self._events = self._events, []
        return events

"""The one loop owner: poll driver -> OperatorCommand -> resolver + safety -> actuator -> physics -> sensing
-> recorder, once per control tick. Only this module advances time.

Headless sessions run as fast as they can and are deterministic (same inputs, same seed: bit-identical
joint trajectories); interactive sessions are paced to the wall clock and count overruns.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from app.actuation.actuators import ACTUATORS, Actuator, JointCommand
from app.control.resolvers import ResolverInput, make_resolver
from app.control.safety import SafetyLayer, SafetyResult
from app.core.command import Frame, Gripper, Mode, OperatorCommand, stop_command
from app.core.config import SessionConfig
from app.core.errors import HmmError
from app.core.observation import Observation
from app.recording.recorder import Recorder
from app.robot.physics import Sim
from app.robot.robot_model import RobotModel
from app.session.hooks import SessionHook, TickRecord
from app.session.metrics import SessionMetrics
from app.session.progress import ProgressBar
from app.session.task import TaskMonitor
from app.session.timing import CycleTimer
from drivers import get_driver_plugin
from drivers.base import Driver, DriverContext
from worlds import get_world_plugin
from worlds.base import World

GRIPPER_SPEED = {Gripper.OPEN: 1.0, Gripper.CLOSE: -1.0, Gripper.HOLD: 0.0}
POSITION_GAIN = 5.0  # [1/s] joint-position mode servo for the velocity interface: qd = gain * (target - q)
LIMITERS = ("", "nonfinite", "position", "velocity", "singularity")
LIMITER_COLOURS = ((150, 150, 150), (230, 40, 40), (255, 150, 40), (240, 220, 60), (180, 110, 240))  # as LIMITERS


class Session:
    """One teleoperation session (see module docstring). Use as a context manager or call close()."""

    def __init__(self, cfg: SessionConfig, driver: Driver | None = None, world: World | None = None,
                 hooks: list[SessionHook] | None = None) -> None:
        self.cfg = cfg
        self.hooks: list[SessionHook] = list(hooks or [])
        self.robot = RobotModel(cfg.urdf, cfg.tool_link, None if cfg.home is None else np.array(cfg.home))
        self.sim = Sim(self.robot, cfg.physics_dt_s, gui=cfg.gui)
        try:
            self._setup(driver, world)
        except BaseException:
            self.sim.close()
            raise

    def _setup(self, driver: Driver | None, world: World | None) -> None:
        cfg, robot = self.cfg, self.robot
        self.world = world or get_world_plugin(cfg.world).create(cfg.extra)
        self.world.build(self.sim)
        self.world.reset(cfg.seed)
        self.sim.reset_arm(robot.home)
        self.home_pose = robot.fk(robot.home)
        self.plan = self.world.plan(self.home_pose)
        ctx = DriverContext(tuple(robot.joint_names), robot.lower, robot.upper, robot.home,
                            tuple(self.plan), cfg.extra)
        self.driver = driver or get_driver_plugin(cfg.driver).create(ctx)
        self.resolver = make_resolver(cfg.resolver)
        self.safety = SafetyLayer(robot.lower, robot.upper, robot.velocity_limit,
                                  margin_rad=getattr(cfg.extra, "limit_margin", 0.01),
                                  sigma_slow=getattr(cfg.extra, "sigma_slow", 0.05),
                                  sigma_stop=getattr(cfg.extra, "sigma_stop", 0.01))
        self.actuator: Actuator = ACTUATORS.get(cfg.actuators)(cfg)
        self.actuator.attach(self.sim)
        self._n_locked = max(1, robot.n - 6)  # redundant joints the seed resolver locks
        self._measured_q = getattr(self.actuator, "measured_q", None)  # encoder readings, if the backend has them
        self.timer = CycleTimer(cfg.loop_dt_s)
        self.metrics = SessionMetrics(cfg, robot.velocity_limit)
        self.recorder = None
        if cfg.record_path is not None:
            self.recorder = Recorder(cfg.record_path, robot.urdf_path, robot.joint_names,
                                     [n for n in robot.off_chain_joints if n.endswith("finger_joint")])
            self.recorder.state_series("/telemetry/resolver/limiter", [n or "none" for n in LIMITERS], LIMITER_COLOURS)
        self.time_s = 0.0
        self.ignore_contacts: set[int] = set()  # body ids whose contact with the arm is not "contact" (held)
        self._tick = 0
        self._last_cmd: OperatorCommand | None = None
        self._last_limiter = ""
        self._poll_every = max(1, round(cfg.loop_hz / cfg.poll_hz))
        self._input_latency_s = 0.0
        self._raw_state = getattr(self.driver, "raw_state", None)
        self._counters = getattr(self.driver, "counters", None)
        self.observation = self._sense(np.zeros(6), SafetyResult(np.zeros(robot.n)))
        self.driver.connect()
        self._connected = True
        self.task = TaskMonitor.from_args(self.world, cfg.extra)  # grasping, task status and metrics (issue 5)
        self.hooks.insert(0, self.task)
        for hook in self.hooks:
            hook.on_start(self)

    # -- stages -------------------------------------------------------------------------------------------
    def _poll(self) -> OperatorCommand:
        """Newest valid command, or the stop command when the driver has none, raised, or went stale."""
        if self._tick % self._poll_every == 0:
            try:
                cmd = self.driver.poll(self.time_s, self.observation)
            except HmmError as exc:  # includes CommandError: an invalid command was rejected
                self.metrics.rejected_commands += 1
                self.event("rejected_command", str(exc), "warn")
                cmd = None
                self._last_cmd = None
            except Exception as exc:  # a faulty driver must never stop the loop; it is counted and logged
                self.metrics.driver_errors += 1
                self.event("driver_error", f"{type(exc).__name__}: {exc}", "error")
                cmd = None
                self._last_cmd = None
            if cmd is None:
                self.metrics.missing_commands += 1
            elif not isinstance(cmd, OperatorCommand):
                self.metrics.rejected_commands += 1
                self.event("rejected_command", f"driver returned {type(cmd).__name__}, not OperatorCommand", "warn")
                self._last_cmd = None
            else:
                self._last_cmd = cmd
                self._input_latency_s = self.time_s - cmd.timestamp_s  # [s] input read -> command used
        cmd = self._last_cmd
        if cmd is None or self.time_s - cmd.timestamp_s > self.driver.stale_after_s:
            return stop_command(self.time_s)
        return cmd

    def _resolve(self, cmd: OperatorCommand, q: np.ndarray, rotation: np.ndarray,
                 jac: np.ndarray) -> tuple[SafetyResult, int, np.ndarray]:
        """Joint velocities for ``cmd``; returns (safety result, candidate, commanded world twist (6,))."""
        robot, dt = self.robot, self.cfg.loop_dt_s
        zero_twist = np.zeros(6)
        if not cmd.enable:
            return self.safety.filter(np.zeros(robot.n), q, dt, jac), -1, zero_twist
        if cmd.mode is Mode.TWIST:
            dx = cmd.physical_twist(self.cfg.max_linear_mps, self.cfg.max_angular_radps)
            if cmd.frame is Frame.TOOL:  # tool-frame twist -> world axes
                dx = np.concatenate([rotation @ dx[:3], rotation @ dx[3:]])
            problem = ResolverInput(jac, dx, q, robot.lower, robot.upper, robot.velocity_limit, dt)
            result, candidate = self.safety.resolve(self.resolver, problem)
            return result, candidate, dx
        if cmd.mode is Mode.JOINT_JOG:
            qd = self._per_joint(cmd.jog, "jog") * robot.velocity_limit * cmd.speed_scale
        else:
            qd = POSITION_GAIN * (self._per_joint(cmd.joint_targets, "joint_targets") - q)
            qd = np.clip(qd, -robot.velocity_limit * cmd.speed_scale, robot.velocity_limit * cmd.speed_scale)
        return self.safety.filter(qd, q, dt, jac), -1, zero_twist

    def _per_joint(self, values: tuple[float, ...] | None, what: str) -> np.ndarray:
        arr = np.asarray(values, dtype=float)
        if arr.shape != (self.robot.n,):
            raise _BadCommand(f"{what} has {arr.size} values; this arm has {self.robot.n} joints")
        return arr

    def _sense(self, commanded: np.ndarray, safety: SafetyResult) -> Observation:
        js = self.sim.joint_state()
        pose, jac = self.robot.pose_and_jacobian(js.q)  # the arm as the operator sees it (simulator truth)
        self._achieved = jac @ js.qd
        self._joint_state, self._pose = js, pose
        # the resolver sees the encoders where the actuator backend has them
        self._q_resolver = js.q if self._measured_q is None else self._measured_q()
        self._jacobian = jac if self._measured_q is None else self.robot.jacobian(self._q_resolver)
        contact = bool(self.sim.arm_contacts(self.ignore_contacts))
        return Observation(time_s=self.time_s, q=js.q, qd=js.qd, tool_position=pose.position,
                           tool_rotation=pose.rotation, gripper_opening_m=js.finger_travel_m,
                           limiter=safety.limiter, severity=safety.severity, in_contact=contact)

    # -- one tick -----------------------------------------------------------------------------------------
    def tick(self) -> Observation:
        """Run one control tick and return the new observation."""
        timer, sim = self.timer, self.sim
        timer.start_tick()
        with timer.section("poll"):
            cmd = self._poll()
        with timer.section("resolve"):
            obs = self.observation
            try:
                result, candidate, dx = self._resolve(cmd, self._q_resolver, obs.tool_rotation, self._jacobian)
            except _BadCommand as exc:
                self.metrics.rejected_commands += 1
                self.event("rejected_command", str(exc), "warn")
                cmd = stop_command(self.time_s)
                result, candidate, dx = SafetyResult(np.zeros(self.robot.n)), -1, np.zeros(6)
            if result.event:
                self.event("nonfinite", result.event, "error")
            if result.limiter != self._last_limiter:
                if result.limiter:
                    self.event("limiter", f"{result.limiter} limiter acts (severity {result.severity:.2f})")
                self._last_limiter = result.limiter
        with timer.section("actuate"):
            target = None if cmd.mode is not Mode.JOINT_POSITION or not cmd.enable else np.array(cmd.joint_targets)
            self.actuator.command(JointCommand(result.qd, target, GRIPPER_SPEED[cmd.gripper]))
        with timer.section("physics"):
            for _ in range(self.cfg.steps_per_tick):
                self.world.before_step(sim)
                self.actuator.before_step(sim)
                sim.step()
        self._tick += 1
        self.time_s = self._tick * self.cfg.loop_dt_s
        with timer.section("sense"):
            self.observation = self._sense(dx, result)
            for kind, text in self.actuator.drain_events():
                self.event(kind, text, "warn")
        with timer.section("hooks"):
            record = TickRecord(self.time_s, cmd, dx, result, candidate, self.observation)
            for hook in self.hooks:
                hook.after_tick(self, record)
        with timer.section("record"):
            self.metrics.add_tick(dx, self._achieved, self._joint_state.qd, result.limiter)
            if self.recorder is not None:
                self._record(cmd, dx, result, candidate)
        timer.end_tick()
        return self.observation

    def _record(self, cmd: OperatorCommand, dx: np.ndarray, result: SafetyResult, candidate: int) -> None:
        js, pose = self._joint_state, self._pose
        values = {
            "/telemetry/joints/q": js.q,
            "/telemetry/joints/qd": js.qd,
            "/telemetry/joints/qd_command": result.qd,
            "/telemetry/tool/pose": np.concatenate([pose.position, pose.quaternion_xyzw()]),
            "/telemetry/tool/twist": self._achieved,
            "/telemetry/command/twist": dx,
            "/telemetry/command/enable": np.array([float(cmd.enable)]),
            "/telemetry/resolver/locked_joint": np.array([float(candidate)]),
            "/telemetry/resolver/locked_joints": np.array([result.info.get(f"locked_{k}", -1.0)
                                                           for k in range(self._n_locked)]),
            "/telemetry/resolver/sigma_min": np.array([result.sigma_min]),
            "/telemetry/resolver/manipulability": np.array([result.manipulability]),
            "/telemetry/resolver/limiter": np.array([float(LIMITERS.index(result.limiter))
                                                     if result.limiter in LIMITERS else -1.0]),
        }
        for key, value in self.actuator.telemetry().items():
            values[f"/telemetry/{key}"] = value
        for hook in self.hooks:
            values.update(hook.scalars())
        if self._raw_state is not None:
            for key, value in self._raw_state().items():
                values[f"/input/{self.driver.name}/{key}"] = np.array([float(value)])
        values["/telemetry/latency/input_to_command_s"] = np.array([self._input_latency_s])
        # the valve (actuator) command of this tick was issued at the tick's start, time_s - loop_dt_s
        values["/telemetry/latency/input_to_valve_s"] = np.array([self.time_s - self.cfg.loop_dt_s - cmd.timestamp_s])
        if self._counters is not None:
            for key, count in self._counters().items():
                values[f"/telemetry/driver/{self.driver.name}/{key}"] = np.array([float(count)])
        fingers = np.full(self.recorder.n_fingers, js.finger_travel_m)
        self.recorder.tick(self.time_s, np.concatenate([js.q, fingers]), values)

    # -- session ------------------------------------------------------------------------------------------
    def set_resolver(self, name: str) -> None:
        """Switch the redundancy resolver live (the next tick uses it)."""
        self.resolver = make_resolver(name)

    def teleport(self, q: np.ndarray) -> Observation:
        """Put the arm at rest at ``q`` [rad] (n,) without advancing time (tests, benchmarks, world resets)."""
        self.sim.reset_arm(self.robot.validate_q(q, "teleport target"), self.sim.joint_state().finger_travel_m)
        self.actuator.attach(self.sim)
        self.resolver.reset()
        self.observation = self._sense(np.zeros(6), SafetyResult(np.zeros(self.robot.n)))
        return self.observation

    def event(self, kind: str, text: str, level: str = "info") -> None:
        """Record an event at the current loop time (and keep it for the metrics)."""
        self.metrics.events.append({"time_s": round(self.time_s, 6), "kind": kind, "text": text})
        if self.recorder is not None:
            self.recorder.event(self.time_s, kind, text, level)

    def run(self) -> dict[str, Any]:
        """Tick until the duration passes or the driver finishes (Ctrl-C ends cleanly); returns the metrics."""
        cfg = self.cfg
        n_ticks = None if cfg.duration_s is None else round(cfg.duration_s * cfg.loop_hz)
        bar = ProgressBar(cfg.duration_s) if cfg.progress and cfg.headless and cfg.duration_s else None
        wall0 = time.perf_counter()
        reason = "duration"
        try:
            while n_ticks is None or self._tick < n_ticks:
                self.tick()
                if cfg.headless and self.task.success:  # the world's own success detection ends the run (issue 5)
                    reason = "success"
                    break
                if getattr(self.driver, "finished", False):
                    reason = "driver_finished"
                    break
                if not cfg.headless:
                    lag = self.time_s - (time.perf_counter() - wall0)
                    if lag > 0:
                        time.sleep(lag)
                    elif -lag > cfg.loop_dt_s:
                        self.metrics.late_ticks += 1
                if bar is not None:
                    bar.update(self.time_s)
        except KeyboardInterrupt:
            reason = "interrupted"
        if bar is not None:
            bar.close()
        return self.metrics.summary(self, time.perf_counter() - wall0, reason)

    def close(self) -> None:
        """Disconnect the driver, finish the recording, close the physics client (idempotent)."""
        for hook in getattr(self, "hooks", []):
            hook.on_close(self)
        self.hooks = []
        if getattr(self, "_connected", False):
            self.driver.disconnect()
            self._connected = False
        if getattr(self, "recorder", None) is not None:
            self.recorder.close()
            self.recorder = None
        self.sim.close()

    def __enter__(self) -> Session:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class _BadCommand(HmmError):
    """A command whose shape does not fit this arm (checked by the loop, which knows the arm)."""

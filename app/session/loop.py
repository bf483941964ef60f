"""The one loop owner: poll driver -> OperatorCommand -> aids, resolver + safety -> actuator -> physics -> sensing
(task stage) -> status lights and driver feedback -> hooks -> telemetry, once per control tick. Only this module
advances time.

Headless sessions run as fast as they can and are deterministic (same inputs, same seed: bit-identical
joint trajectories); interactive sessions, and every session whose driver is ``live`` (a person on a device,
whose watchdogs count wall-clock time), are paced to the wall clock and count overruns.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from app.actuation.actuators import ACTUATORS, Actuator, JointCommand
from app.control.resolvers import make_resolver
from app.control.safety import SafetyResult
from app.core.command import Gripper, Mode, OperatorCommand, stop_command
from app.core.command_log import default_log_path
from app.core.config import SessionConfig
from app.core.errors import CommandError, OutputError
from app.core.feedback import Feedback
from app.core.observation import Observation
from app.recording.process import RecorderProcess
from app.recording.recorder import Recorder
from app.robot.contact import ContactSensor
from app.robot.physics import Sim
from app.robot.robot_model import RobotModel
from app.session.aids import AidStage
from app.session.context import ConsoleAccess, Event, KinematicState, SessionInfo, TickContext
from app.session.feedback_stage import build_feedback, takes_feedback
from app.session.gate import CommandGate
from app.session.hooks import SessionHook
from app.session.injection import InjectedDriver, inject
from app.session.lights import LightsConfig, StatusLights
from app.session.metrics import SessionMetrics
from app.session.output_guard import OutputGuard, describe
from app.session.pedal import with_pedal
from app.session.progress import ProgressBar
from app.session.schema import LIMITER_COLOURS, LIMITERS, latency_scalars, loop_scalars, prefixed
from app.session.task import TaskMonitor, TaskTick
from app.session.telemetry import NullSink, RecordingSink
from app.session.timing import CycleTimer
from app.session.twist import make_safety, resolve
from drivers import get_driver_plugin
from drivers.base import ConsoleAttachable, Driver, DriverContext, Health
from worlds import get_world_plugin
from worlds.base import World

GRIPPER_SPEED = {Gripper.OPEN: 1.0, Gripper.CLOSE: -1.0, Gripper.HOLD: 0.0}


class Session:
    """One teleoperation session (see module docstring). Use as a context manager or call close().

    Args:
        cfg: the session's configuration.
        driver: the operator's driver (None: the one ``cfg.driver`` names); world: likewise ``cfg.world``.
        hooks: observers called after every tick, in this order.
        lights: status light thresholds (None: the defaults).

    Attributes:
        device: the operator's own driver; operator: it with any ``--pedal`` dead-man (else the device);
            link: the injected link around that (None: no ``--inject-*``); driver: what the loop polls (the
            link, else the operator).
        task: the task stage; aids: the aid stage; lights: the status lights; gate: the input gate (its counters).
        observation, kinematics, task_tick: the state after the last tick; time_s: the loop time [s].
    """

    def __init__(self, cfg: SessionConfig, driver: Driver | None = None, world: World | None = None,
                 hooks: list[SessionHook] | None = None, lights: LightsConfig | None = None) -> None:
        self.cfg = cfg
        self.hooks: list[SessionHook] = list(hooks or [])
        self._started: list[SessionHook] = []  # hooks whose on_start returned (they get on_close)
        self._connected = False
        self.sink: NullSink | RecordingSink = NullSink()
        self.task: TaskMonitor | None = None
        self.robot = RobotModel(cfg.urdf, cfg.tool_link, None if cfg.home is None else np.array(cfg.home))
        self.sim = Sim(self.robot, cfg.physics_dt_s, gui=cfg.gui)
        try:
            self._setup(driver, world, lights or LightsConfig())
        except BaseException:
            self.close()
            raise

    def _setup(self, driver: Driver | None, world: World | None, lights: LightsConfig) -> None:
        """Build the world, the driver (behind any injected link), resolver, safety, actuators, recording, the
        task stage and the lights; sense once; connect the driver; start the hooks in order."""
        cfg, robot = self.cfg, self.robot
        self.world = world or get_world_plugin(cfg.world).make(cfg.world_config)
        self.world.build(self.sim)
        self.world.reset(cfg.seed)
        self.sim.reset_arm(robot.home)
        self.contacts = ContactSensor(self.sim)  # the hand's contact wrench and grip force, for force feedback
        self.home_pose = robot.fk(robot.home)
        self.plan = self.world.plan(self.home_pose)
        ctx = DriverContext(tuple(robot.joint_names), robot.lower, robot.upper, robot.home,
                            tuple(self.plan), cfg.driver_config)
        self.device = driver or get_driver_plugin(cfg.driver).make(ctx)  # the operator's own driver
        self.operator: Driver = with_pedal(self.device, cfg.aids) or self.device  # a second-device dead-man
        self.link: InjectedDriver | None = inject(self.operator, cfg)  # latency/loss injection, before connect
        self.driver: Driver = self.link or self.operator  # what the loop polls
        self.resolver = make_resolver(cfg.resolver)
        self.safety = make_safety(robot, cfg)
        self.actuator: Actuator = ACTUATORS.get(cfg.actuators)(cfg)
        self.actuator.attach(self.sim)
        self._n_locked = max(1, robot.n - 6)  # redundant joints the seed resolver locks
        self.timer = CycleTimer(cfg.loop_dt_s)
        self._dt_s, self._steps = cfg.loop_dt_s, cfg.steps_per_tick  # (properties of the config: read once)
        # the per-step world hook, skipped for worlds that keep World's empty one (most)
        self._world_step = None if type(self.world).before_step is World.before_step else self.world.before_step
        self.metrics = SessionMetrics(cfg, robot.velocity_limit)
        self._recording = cfg.record_path is not None
        log = cfg.recording.commands_out or (default_log_path(cfg.record_path) if self._recording else None)
        self.guard = OutputGuard({"--record": cfg.record_path, "--commands-out": log,
                                  "--metrics-out": cfg.metrics_path})
        self.output_error: str | None = None  # why an output stopped being writable (the run ended there)
        if self._recording:
            # a recording that is compacted at the end gets its footer (index) then: Rerun would hold it in memory
            recorder = Recorder if cfg.recording.in_loop else RecorderProcess
            self.sink = RecordingSink(recorder(cfg.record_path, robot.urdf_path, robot.joint_names,
                                               list(self.sim.finger_names), write_footer=not cfg.recording.compact))
        self.time_s = 0.0
        self._tick = 0
        self._last_limiter = ""
        self._pending: list[Event] = []  # events since the last tick's hooks ran
        self._stop_reason: str | None = None
        self._errors_seen = 0
        self.gate = CommandGate(self.driver, round(cfg.loop_hz / cfg.poll_hz), self.event)
        self.task = TaskMonitor(self.world, cfg.grasp)  # grasping, task status and metrics
        self.task_tick: TaskTick = self.task.start(self.sim, self.sink, self.event)
        self.aids = AidStage(cfg.aids, self.world, self.sim, robot, self.task.bodies, self.event,
                             cfg.max_linear_mps, cfg.max_angular_radps, cfg.loop_dt_s)
        self.kinematics = self._kinematics()
        self.observation = self._observe(SafetyResult(np.zeros(robot.n)))
        self.lights = StatusLights(lights, robot.joint_names, robot.lower, robot.upper, cfg.loop_dt_s,
                                   self.observation.gripper_opening_m)
        self.lights.declare(self.sink)  # the recorded light and limiter indices as named, coloured states
        self.sink.state_series("/telemetry/resolver/limiter", [n or "none" for n in LIMITERS], LIMITER_COLOURS)
        self.driver.connect()
        self._connected = True
        info = SessionInfo(cfg, tuple(robot.joint_names), robot.lower, robot.upper, robot.home, self.home_pose,
                           self.driver.name, self.driver.stale_after_s, self.world.name, self.world.camera_target(),
                           self.observation, self.time_s, self.sim, self.sink, self._console_access(),
                           tuple(self.plan))
        for hook in self.hooks:
            hook.on_start(info)
            self._started.append(hook)
        self.task.log_shapes(self.time_s)  # after the hooks set the recording up (layout, live viewer)

    def _console_access(self) -> ConsoleAccess:
        attach = self.device.attach_surface if isinstance(self.device, ConsoleAttachable) else None
        return ConsoleAccess(tuple(self.operator.console_keys), self._console_keys, attach, self.aids.toggle)

    def _console_keys(self, pressed: frozenset[str]) -> None:
        try:
            self.operator.on_console_keys(pressed)
        except Exception as exc:  # a faulty driver never stops the loop
            self.gate.fault(exc)

    # -- sensing ------------------------------------------------------------------------------------------
    def _kinematics(self) -> KinematicState:
        js = self.sim.joint_state()
        pose, jac = self.robot.pose_and_jacobian(js.q)  # the arm as the operator sees it (simulator truth)
        measured = self.actuator.measured_q()  # the resolver sees the encoders where the backend has them
        q_meas, jac_meas = (js.q, jac) if measured is None else (measured, self.robot.jacobian(measured))
        return KinematicState(js.q, js.qd, q_meas, pose, jac_meas, jac @ js.qd, js.finger_travel_m)

    def _observe(self, safety: SafetyResult) -> Observation:
        kin, pose = self.kinematics, self.kinematics.pose
        contact = self.sim.arm_touches(self.task_tick.ignore)
        return Observation(time_s=self.time_s, q=kin.q_true, qd=kin.qd_true, tool_position=pose.position,
                           tool_rotation=pose.rotation, gripper_opening_m=kin.finger_travel_m,
                           limiter=safety.limiter, severity=safety.severity, in_contact=contact)

    # -- one tick -----------------------------------------------------------------------------------------
    def tick(self) -> Observation:
        """Run one control tick and return the new observation."""
        timer, sim, cfg = self.timer, self.sim, self.cfg
        timer.start_tick()
        with timer.section("poll"):
            cmd = self.gate.command(self._tick, self.time_s, self.observation)
        with timer.section("resolve"):
            kin = self.kinematics
            self.aids.idle()
            try:
                result, candidate, dx = resolve(cmd, kin.q_measured, self.observation.tool_rotation, kin.jacobian,
                                                self.robot, self.resolver, self.safety, cfg, self._shape)
            except CommandError as exc:  # a command that does not fit this arm
                self.gate.reject(str(exc))
                cmd = stop_command(self.time_s)
                result, candidate, dx = SafetyResult(np.zeros(self.robot.n)), -1, np.zeros(6)
            if result.event:
                self.event("nonfinite", result.event, "error")
            if result.limiter != self._last_limiter:
                if result.limiter:
                    self.event("limiter", f"{result.limiter} limiter acts (severity {result.severity:.2f})")
                self._last_limiter = result.limiter
            result = self.aids.finish(result, cmd.enable, kin.q_measured, self.safety)
        with timer.section("actuate"):
            target = None if cmd.mode is not Mode.JOINT_POSITION or not cmd.enable else np.array(cmd.joint_targets)
            self.actuator.command(JointCommand(result.qd, target, GRIPPER_SPEED[cmd.gripper]))
        with timer.section("physics"):
            world_step, actuator_step, step = self._world_step, self.actuator.before_step, sim.step
            for _ in range(self._steps):
                if world_step is not None:
                    world_step(sim)
                actuator_step(sim)
                step()
        self._tick += 1
        self.time_s = self._tick * self._dt_s
        with timer.section("sense"):
            kin = self.kinematics = self._kinematics()
            for kind, text in self.actuator.drain_events():
                self.event(kind, text, "warn")
            self.task_tick = self.task.update(self.time_s, cmd.gripper, kin.pose.position)
            self.observation = self._observe(result)
        # the valve (actuator) command of this tick was issued at the tick's start, time_s - loop_dt_s
        latency = self.time_s - self._dt_s - cmd.timestamp_s
        with timer.section("hooks"):
            health = self.driver.health
            events = ()
            if self._pending:
                events, self._pending = tuple(self._pending), []
            feedback = self._feedback(cmd, result, health, events)
            ctx = None
            if self.hooks or self._recording:  # (nobody reads a context otherwise)
                ctx = TickContext(self.time_s, self._tick - 1, self._dt_s, cmd, dx, result, candidate,
                                  self.observation, kin, events, self.task_tick.status, latency, health, feedback,
                                  self.sink, self.request_stop, self.aids.last,
                                  None if self.link is None else self.link.newest)
                for hook in self.hooks:
                    hook.after_tick(ctx)
        with timer.section("metrics"):  # the session's own figures (kept with or without a recording)
            self.metrics.add_tick(dx, kin.achieved_twist, kin.qd_true, result.limiter)
            self.metrics.add_latency(latency, cmd.enable)
        with timer.section("record"):
            if ctx is not None and self._recording:
                self._record(ctx)
        timer.end_tick()
        return self.observation

    def _shape(self, twist: np.ndarray) -> np.ndarray:
        """The aid stage on this tick's world twist (6,) (twist mode, dead-man held)."""
        return self.aids.shape(twist, self.kinematics, self.task_tick.held)

    def _feedback(self, cmd: OperatorCommand, result: SafetyResult, health: Health,
                  events: tuple[Event, ...]) -> Feedback | Callable[[], Feedback]:
        """Step the status lights and send the driver this tick's feedback (a failing driver is counted). A driver
        that takes no feedback is sent none: then this returns how to build it from this tick's values, for the
        hooks' :class:`TickContext` to call if one reads it."""
        obs = self.observation
        driver_error = self.gate.driver_errors > self._errors_seen
        self._errors_seen = self.gate.driver_errors
        estop = bool(self.driver.estopped)
        lights = self.lights
        inputs = lights.inputs(self.time_s, health, estop, driver_error, cmd, result, obs, events,
                               self.actuator.valves())
        lights.update(self.time_s, health, inputs, self.sink)
        held = self.task_tick.held
        held_key = None if held is None else (held.body_id, held.link_index)
        build = functools.partial(build_feedback, self.robot, self.contacts, self.time_s, lights.state("interface"),
                                  lights.state("manipulator"), lights.fault, result, obs, cmd.gripper, held_key,
                                  estop, self.kinematics, self.contacts.points(held_key))
        if not takes_feedback(self.driver):  # (asked every tick: a driver's send_feedback may be replaced live)
            return build
        feedback = build()
        try:
            self.driver.send_feedback(feedback)
        except Exception as exc:  # a faulty driver never stops the loop
            self.gate.fault(exc)
        return feedback

    def _record(self, ctx: TickContext) -> None:
        """The tick's telemetry row: the loop's schema, the actuator's, the driver's inputs and counters."""
        name = self.driver.name
        values = loop_scalars(ctx.kinematics, ctx.command, ctx.twist, ctx.safety, ctx.candidate, self._n_locked)
        for key, value in self.actuator.telemetry().items():
            values[f"/telemetry/{key}"] = value
        values.update(prefixed(f"/input/{name}", self.driver.raw_state()))
        values.update(latency_scalars(self.gate.input_latency_s, ctx.latency_s))
        values.update(prefixed(f"/telemetry/driver/{name}", self.driver.counters()))
        values.update(prefixed(f"/feedback/{name}", self.driver.feedback_state()))  # what the operator's device got
        values.update(self.aids.scalars())
        self.sink.scalars(values)
        self.sink.end_tick(self.time_s, ctx.kinematics.q_true, ctx.kinematics.finger_travel_m)

    # -- session ------------------------------------------------------------------------------------------
    def set_resolver(self, name: str) -> None:
        """Switch the redundancy resolver live (the next tick uses it); an unknown name keeps the current one."""
        self.resolver = make_resolver(name)

    def teleport(self, q: np.ndarray) -> Observation:
        """Put the arm at rest at ``q`` [rad] (n,) without advancing time (tests, benchmarks, world resets)."""
        self.sim.reset_arm(self.robot.validate_q(q, "teleport target"), self.sim.joint_state().finger_travel_m)
        self.actuator.attach(self.sim)
        self.resolver.reset()
        self.aids.reset()
        self.kinematics = self._kinematics()
        self.observation = self._observe(SafetyResult(np.zeros(self.robot.n)))
        return self.observation

    def event(self, kind: str, text: str, level: str = "info") -> None:
        """Record an event at the current loop time (kept for the metrics and the next tick's hooks)."""
        self.metrics.events.append({"time_s": round(self.time_s, 6), "kind": kind, "text": text})
        self._pending.append(Event(self.time_s, kind, text, level))
        self.sink.event(self.time_s, kind, text, level)

    def request_stop(self, reason: str) -> None:
        """End the session after the current tick (hooks call this through their TickContext)."""
        if self._stop_reason is None:
            self._stop_reason = reason
            self.event("stop", reason)

    def summary(self, wall_time_s: float = 0.0, end_reason: str = "") -> dict[str, Any]:
        """The metrics dictionary (``--metrics-out``) as of now."""
        parts: list[dict[str, Any]] = [self.task.metrics(), self.lights.metrics(), self.aids.metrics()]
        counters = self.driver.counters()
        if counters:
            parts.append({"driver_counters": dict(counters)})
        if self.link is not None:
            parts.append(self.link.metrics())
        parts += [hook.metrics() for hook in self.hooks]
        if self.output_error is not None:
            parts.append({"output_error": self.output_error})
        gate = self.gate
        counts = {"rejected_commands": gate.rejected_commands, "missing_commands": gate.missing_commands,
                  "driver_errors": gate.driver_errors}
        return self.metrics.summary(self.time_s, self.timer, self.observation.q, counts, wall_time_s, end_reason,
                                    parts)

    @property
    def paced(self) -> bool:
        """True when :meth:`run` keeps loop time to the wall clock: interactive, or the device is ``live`` (its
        wall-clock watchdogs must see the time the arm moves), headless or not."""
        return not self.cfg.headless or bool(self.device.live)

    def run(self) -> dict[str, Any]:
        """Tick until the duration passes, the world's task succeeds (headless), the driver finishes or a hook
        asks to stop (Ctrl-C ends cleanly too); returns the metrics."""
        cfg = self.cfg
        n_ticks = None if cfg.duration_s is None else round(cfg.duration_s * cfg.loop_hz)
        bar = ProgressBar(cfg.duration_s) if cfg.progress and cfg.headless and cfg.duration_s else None
        paced = self.paced
        wall0 = time.perf_counter()
        reason = "duration"
        try:
            while n_ticks is None or self._tick < n_ticks:
                try:
                    self.tick()
                except OutputError as exc:
                    problem: str | None = str(exc)
                except OSError as exc:  # a hook's or the sink's write failed: a full disk, a size limit, I/O
                    problem = str(describe(exc, "an output", getattr(exc, "filename", None)))
                else:
                    problem = self.guard.check(self.time_s, self.sink.problem)
                if problem is not None:
                    self._output_failed(problem)
                    reason = "output_error"
                    break
                if self._stop_reason is not None:
                    reason = "interrupted"
                    break
                if cfg.headless and self.task_tick.success:  # the world's own success detection ends the run
                    reason = "success"
                    break
                if self.driver.finished:
                    reason = "driver_finished"
                    break
                if paced:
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
        return self.summary(time.perf_counter() - wall0, reason)

    def _output_failed(self, problem: str) -> None:
        """Log why an output failed (an ``output_error`` event) and keep it for the metrics."""
        if self.output_error is None:
            self.output_error = problem
            self.event("output_error", problem, "error")

    def close(self) -> None:
        """Close the hooks, disconnect the driver, finish the recording, close the physics client (idempotent).
        A recording that cannot be finished (its disk filled) sets :attr:`output_error` instead of raising."""
        started, self._started = self._started, []
        try:
            for hook in started:
                hook.on_close()
        finally:
            try:
                if self._connected:
                    self._connected = False
                    self.driver.disconnect()
            finally:
                if self.task is not None:
                    self.task.close()
                sink, self.sink = self.sink, NullSink()
                try:
                    sink.close()
                except (RuntimeError, OSError) as exc:  # Rerun's writer died, or the final write failed
                    if self.output_error is None:
                        self.output_error = (f"--record {self.cfg.record_path} could not be finished ({exc}); "
                                             "it is incomplete: free some space and run 'python main.py repair'")
                finally:
                    self.sim.close()

    def __enter__(self) -> Session:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

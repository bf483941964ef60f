"""What a hook is handed: :class:`SessionInfo` once before the first tick and a frozen :class:`TickContext`
after every tick. Hooks never see the Session; they log through the context's sink and end the session
with ``request_stop(reason)``.

:class:`KinematicState` is the sensing stage's result (pink's ``Configuration`` idea): the joint state and
everything computed from it once per tick, so later stages read one value instead of hidden attributes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from app.control.aids import AidResult
from app.control.safety import SafetyResult
from app.core.command import OperatorCommand
from app.core.config import SessionConfig
from app.core.feedback import Feedback
from app.core.observation import Observation, Waypoint
from app.robot.physics import Sim
from app.robot.robot_model import Pose
from app.session.telemetry import TelemetrySink
from drivers.base import Health
from worlds.base import TaskStatus


@dataclass(frozen=True, eq=False)
class KinematicState:
    """The arm after a tick's physics steps.

    Attributes:
        q_true, qd_true: simulator joint angles [rad] and speeds [rad/s], shape (n,) (ground truth).
        q_measured: joint angles [rad] (n,) the resolver sees: the encoders where the actuators have them.
        pose: the tool pose at ``q_true`` (what the operator sees).
        jacobian: the tool Jacobian (6, n) at ``q_measured`` (what the resolver uses next tick).
        achieved_twist: the tool's world twist (6,) [m/s, rad/s] from ``q_true`` and ``qd_true``.
        finger_travel_m: mean finger travel [m] from the closed stop.
    """

    q_true: np.ndarray
    qd_true: np.ndarray
    q_measured: np.ndarray
    pose: Pose
    jacobian: np.ndarray
    achieved_twist: np.ndarray
    finger_travel_m: float = 0.0


@dataclass(frozen=True)
class Event:
    """One session event: loop time [s], kind ("grasp", "overload", "driver_error", ...), text and level."""

    time_s: float
    kind: str
    text: str
    level: str = "info"


@dataclass(frozen=True)
class ConsoleAccess:
    """What the driver offers the operator console (the console gets these, never the driver).

    Attributes:
        keys: pygame key names the driver wants to see held ("space", "up", "w", ...).
        on_keys: called with the subset of ``keys`` held now.
        attach_surface: draws the driver's own strip into a surface of the console; None: the driver draws none.
        toggle_aid: switches a twist aid on or off by name (the console's aid keys; docs/operator-aids.md).
    """

    keys: tuple[str, ...] = ()
    on_keys: Callable[[frozenset[str]], None] = lambda pressed: None
    attach_surface: Callable[[object], None] | None = None
    toggle_aid: Callable[[str], None] = lambda name: None


@dataclass(frozen=True, eq=False)
class SessionInfo:
    """The session as a hook may know it, before the first tick.

    Attributes:
        cfg: the session's configuration.
        joint_names, lower, upper, home: the arm's chain joints, limits [rad] (n,) and home pose [rad] (n,).
        home_pose: the tool pose at home.
        driver_name, stale_after_s: the driver (as the loop polls it: with any injected link) and the age [s]
            after which its input yields no motion.
        world_name: the task world; camera_target: its point [m] (3,) for the cameras to look at, or None.
        observation: the state before the first tick; time_s: the loop time [s] then.
        sim: the physics world, read-only for hooks (cameras mirror its bodies; only the loop steps it).
        sink: where to log; console: the driver's console abilities.
        plan: the world's waypoint plan (what the scripted operator follows; a remote station is sent it).
    """

    cfg: SessionConfig
    joint_names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    home: np.ndarray
    home_pose: Pose
    driver_name: str
    stale_after_s: float
    world_name: str
    camera_target: np.ndarray | None
    observation: Observation
    time_s: float
    sim: Sim
    sink: TelemetrySink
    console: ConsoleAccess = ConsoleAccess()
    plan: tuple[Waypoint, ...] = ()


@dataclass(frozen=True, eq=False)
class TickContext:
    """One finished control tick, as every hook sees it.

    Attributes:
        time_s: loop time [s] at the end of the tick; tick: its index (0 for the first); dt_s: the tick [s].
        command: the command the loop acted on (the stop command when none was valid).
        twist: commanded tool twist in world axes after scaling, shape (6,) [m/s, rad/s].
        safety: the safety layer's result (joint velocities sent, limiter, severity).
        candidate: the resolver's chosen candidate (-1 if none).
        observation: the state measured after the physics steps (what the driver sees next poll).
        kinematics: the sensing stage's :class:`KinematicState`.
        events: the events logged since the previous tick's hooks ran, oldest first.
        task: the world's task status this tick.
        latency_s: input-to-valve latency [s]: the tick's start, when the command reached the actuators,
            minus the command's timestamp, when its input was read.
        health: the driver's health this tick.
        feedback: what the loop sent the driver this tick (lights, limiter, contact, ...); for a driver that takes
            no feedback the loop builds it only when a hook first reads it (the same value: its inputs are this
            tick's, taken when the tick ran). Constructed from ``feedback_source``: the Feedback, or how to build it.
        sink: where to log.
        request_stop: ends the session after this tick, ``request_stop(reason)``.
        aids: what the twist aids did this tick (docs/operator-aids.md).
        operator_command: the newest command the operator's device sent, before any injected link (None: no
            link; the loop acts on it at once, so ``command`` is it).
    """

    time_s: float
    tick: int
    dt_s: float
    command: OperatorCommand
    twist: np.ndarray
    safety: SafetyResult
    candidate: int
    observation: Observation
    kinematics: KinematicState
    events: tuple[Event, ...]
    task: TaskStatus
    latency_s: float
    health: Health
    feedback_source: Feedback | Callable[[], Feedback]
    sink: TelemetrySink
    request_stop: Callable[[str], None]
    aids: AidResult = field(default_factory=lambda: AidResult(np.zeros(6)))
    operator_command: OperatorCommand | None = None

    @property
    def feedback(self) -> Feedback:
        """The tick's :class:`Feedback` (see the class docstring), built on first use and kept."""
        source = self.feedback_source
        if not isinstance(source, Feedback):
            source = source()
            object.__setattr__(self, "feedback_source", source)
        return source

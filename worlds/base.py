"""The World contract: what a task world builds, resets, scores and plans. Worlds never read input.

Contract, checked by :func:`worlds.conformance.check_world` (run over every registered world by
``tests/test_world_conformance.py``; run it on your own world too):

1. ``build(sim)`` creates the world's bodies in ``sim.client`` (the arm and floor already exist).
2. ``reset(seed)`` puts every body in its start state; the same seed gives the same state.
3. ``status(sim)`` reports :class:`TaskStatus` each tick (progress in [0, 1], success, a phase name,
   per-world details as plain floats).
4. ``plan(tool_home)`` returns the scripted operator's waypoints for the task.
5. ``before_step(sim)`` (optional) runs before every physics step, e.g. for crane loads; it sees only
   the simulator, never the operator's command.
6. ``bodies()`` (optional) lists the world's bodies for recording, grasping and contact metrics
   (:class:`WorldBody`: name, PyBullet body and link, primitive shapes, graspable or not).
7. ``camera_target()`` (optional) is the point [m] the operator's cameras look at (None: below and ahead of
   the tool's home position).
8. ``keep_out()``, ``guide()`` and ``proximity()`` (optional) declare the operator aids' geometry
   (:mod:`app.core.aids`, docs/operator-aids.md): zones the tool and the held object may not enter (the floor by
   default), the guidance fixture's axis (none by default) and the proximity slow-down distances.

A world that needs other Bullet settings (sub-steps for stiff contact stacks, solver iterations) sets them in
``build`` with ``sim.client.setPhysicsEngineParameter(numSubSteps=..., numSolverIterations=...)``.

Plugins register a :class:`WorldPlugin` in ``worlds/__init__.py``'s ``WORLD_MODULES``. The module holding
``PLUGIN`` stays light (no pybullet: it is imported for ``--help`` and flag parsing): it declares the world's
settings class (``config_class``, whose fields are its flags) and a factory that imports the world itself.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from app.core.settings import resolve_config

if TYPE_CHECKING:  # annotations only: this module is imported by light plugin modules
    import numpy as np

    from app.core.aids import GuideAxis, KeepOutZone, ProximityDistances
    from app.core.observation import Waypoint
    from app.robot.physics import Sim
    from app.robot.robot_model import Pose
    from worlds.primitives import Shape


@dataclass(frozen=True)
class TaskStatus:
    """A world's task status: progress in [0, 1], success, phase name and numeric details."""

    progress: float = 0.0
    success: bool = False
    phase: str = ""
    details: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class WorldBody:
    """One recorded body of a world.

    Attributes:
        name: entity name, recorded at ``/world/<name>`` (may contain "/" for groups, e.g. "chain/link_0").
        body_id: PyBullet body unique id.
        link_index: link of a multi-link body (-1: the base).
        shapes: primitives in the body's centre-of-mass frame (the frame PyBullet reports).
        graspable: the gripper may grasp it (the fingers touching it is manipulation, not a collision).
        static: never moves (its pose is recorded once).
        payload: when grasped, the gripper carries its whole weight (a free body; a chain link hanging from
            the crane is not), so its mass is added to the arm's dynamic model while held (app/session/grasp.py).
    """

    name: str
    body_id: int
    link_index: int = -1
    shapes: tuple[Shape, ...] = ()
    graspable: bool = False
    static: bool = False
    payload: bool = True


class World(ABC):
    """Base class of every task world."""

    name: str = ""

    @abstractmethod
    def build(self, sim: Sim) -> None:
        """Create the world's bodies in ``sim.client``."""

    @abstractmethod
    def reset(self, seed: int) -> None:
        """Return every world body to its start state (deterministic in ``seed``)."""

    @abstractmethod
    def status(self, sim: Sim) -> TaskStatus:
        """Task progress and success as measured in the simulator now."""

    @abstractmethod
    def plan(self, tool_home: Pose) -> list[Waypoint]:
        """Waypoints for the scripted operator, given the tool's home pose."""

    def before_step(self, sim: Sim) -> None:  # noqa: B027 - optional hook, empty by default
        """Per-physics-step hook (optional)."""

    def bodies(self) -> list[WorldBody]:
        """The world's bodies (after ``build``) for recording, grasping and contact metrics; none by default."""
        return []

    def camera_target(self) -> np.ndarray | None:
        """The world point [m] (3,) the cameras should look at; None (the default): the rig's own choice."""
        return None

    def keep_out(self) -> tuple[KeepOutZone, ...]:
        """Zones the tool and the held object may not enter (``--aids keepout``); by default the floor."""
        from app.core.aids import FLOOR_ZONE  # imported when used: this module stays light

        return (FLOOR_ZONE,)

    def guide(self) -> GuideAxis | None:
        """The guidance fixture's axis and capture region (``--aids fixture``); None (the default): no fixture."""
        return None

    def proximity(self) -> ProximityDistances:
        """The proximity slow-down's distances (``--aids proximity``); by default 0.40 m and 0.05 m."""
        from app.core.aids import ProximityDistances  # imported when used: this module stays light

        return ProximityDistances()


@dataclass(frozen=True)
class WorldPlugin:
    """A registered world.

    Attributes:
        name, summary: the ``--world`` name and a one-line description.
        create: factory taking the world's settings (an instance of ``config_class``, or None without one).
        config_class: the world's frozen settings dataclass (its fields declare the flags), or None.
    """

    name: str
    summary: str
    create: Callable[[object | None], World]
    config_class: type | None = None

    def make(self, config: object | None = None) -> World:
        """The world with ``config`` (None: the defaults); ConfigError for another settings class."""
        return self.create(resolve_config("world", self.name, self.config_class, config))

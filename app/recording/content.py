"""What a recording holds, as its review layout needs it (:class:`ReviewContent`), and the 3D view's framing.

The recorder stores the content as JSON in the recording (``LAYOUT_PROPERTY``), so repair and compaction
rebuild exactly the layout the session ended with (:mod:`app.recording.repair`).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from rerun.urdf import UrdfTree

from app.recording.series import LATENCY, Series, StateSeries, describe
from app.recording.urdf_kinematics import link_origins
from app.recording.world_shapes import shape_corners

if TYPE_CHECKING:
    from worlds.primitives import Shape

VIEW_FOV_Y_DEG = 55.0  # [deg] the 3D view's vertical field of view (Rerun's default eye)
LAYOUT_PROPERTY = "review_layout"  # recording property holding the layout's ReviewContent as JSON
TELEMETRY = ("entities", "columns", "fixed_rows")  # the layouts of the series, oldest first (ReviewContent)


@dataclass(frozen=True)
class Framing:
    """The 3D view's initial eye: position and look target [m] in the world frame."""

    eye_m: tuple[float, float, float]
    target_m: tuple[float, float, float]

    @classmethod
    def around(cls, points: np.ndarray, base_m: np.ndarray) -> Framing:
        """An eye that sees every point (N, 3) [m]: behind and beside the arm's base ``base_m`` (3,), raised,
        looking at the middle of their bounding box across the base, at a distance that fits the box."""
        lo, hi = points.min(axis=0), points.max(axis=0)
        centre = (lo + hi) / 2
        radius = max(0.5, float(np.linalg.norm(hi - lo)) / 2)
        across = (centre - base_m) * np.array([1.0, 1.0, 0.0])
        across = across / np.linalg.norm(across) if np.linalg.norm(across) > 0.05 else np.array([0.0, 1.0, 0.0])
        side = np.cross([0.0, 0.0, 1.0], across)
        direction = -0.75 * across - 0.55 * side + 0.45 * np.array([0.0, 0.0, 1.0])  # from the target to the eye
        distance = 1.15 * radius / np.sin(np.radians(VIEW_FOV_Y_DEG / 2))
        eye = centre + distance * direction / np.linalg.norm(direction)
        return cls(tuple(float(v) for v in eye), tuple(float(v) for v in centre))


@dataclass(frozen=True)
class ReviewContent:
    """What the recording holds, as the layout needs it.

    Attributes:
        cameras: camera names (``/cameras/<name>/image``).
        series: scalar entity paths recorded and the number of values in each row.
        joint_names: the arm's chain joints (names of the per-joint series).
        states: state-index entities and their states (plotted as named bands).
        framing: the 3D view's initial eye (None: Rerun's default around the scene).
        duration_s: the session's length [s] once known: the plots then start ``LEGEND_MARGIN`` of it before
            t = 0, so each legend (top left) sits over that empty strip instead of the curves.
        peaks: the largest value of each latency series [s] once known: their plots then span 0 to above it
            (at least ``LATENCY_FLOOR_S``), so a constant latency still shows on a labelled axis.
        columns: the series are components of a few wide entities (:mod:`app.recording.columns`); False for
            recordings made before that, with one entity per series.
        fixed_rows: each row of a series is one fixed-size list of its values (plotted through the selector
            ``[]``); False for columnar recordings made before that, whose rows are lists of scalars.
    """

    cameras: tuple[str, ...] = ()
    series: Mapping[str, int] = field(default_factory=dict)
    joint_names: tuple[str, ...] = ()
    states: Mapping[str, StateSeries] = field(default_factory=dict)
    framing: Framing | None = None
    duration_s: float | None = None
    peaks: Mapping[str, float] = field(default_factory=dict)
    columns: bool = False
    fixed_rows: bool = False

    def to_json(self) -> str:
        """This content as JSON (stored in the recording, so repair and compaction rebuild the same layout)."""
        f = self.framing
        return json.dumps({"cameras": list(self.cameras), "series": dict(sorted(self.series.items())),
                           "joint_names": list(self.joint_names),
                           "states": {p: [list(s.names), [list(c) for c in s.colours]] for p, s in self.states.items()},
                           "framing": None if f is None else [list(f.eye_m), list(f.target_m)],
                           "duration_s": self.duration_s, "peaks": dict(self.peaks),
                           "telemetry": TELEMETRY[2 if self.fixed_rows else 1 if self.columns else 0]})

    @classmethod
    def from_json(cls, text: str) -> ReviewContent:
        """The content :meth:`to_json` wrote."""
        d = json.loads(text)
        f = d.get("framing")
        return cls(cameras=tuple(d.get("cameras", ())), series=dict(d.get("series", {})),
                   joint_names=tuple(d.get("joint_names", ())),
                   states={p: StateSeries(tuple(n), tuple(tuple(c) for c in cs)) for p, (n, cs) in
                           d.get("states", {}).items()},
                   framing=None if f is None else Framing(tuple(f[0]), tuple(f[1])), duration_s=d.get("duration_s"),
                   peaks=d.get("peaks", {}), columns=d.get("telemetry") in TELEMETRY[1:],
                   fixed_rows=d.get("telemetry") == TELEMETRY[2])

    def describe(self, path: str) -> Series:
        """Names, colours and unit of the scalar entity ``path`` (a state band's states for its ``by_state``)."""
        return describe(path, self.series.get(path, 1), self.joint_names)


class ContentTracker:
    """Collects, as the recorder logs them, what the layout needs: cameras, world bodies, series and their
    widths, declared states, latency peaks; frames the 3D view once (:meth:`content`).

    Args:
        tree: the arm's URDF; animated: the joints of the recorder's joint values, in order;
        joint_names: the chain joints.
    """

    def __init__(self, tree: UrdfTree, animated: Sequence[str], joint_names: Sequence[str]) -> None:
        self.tree, self.animated, self.joint_names = tree, list(animated), tuple(joint_names)
        self.states: dict[str, StateSeries] = {}
        self.widths: dict[str, int] = {}  # values per row of each scalar entity
        self.cameras: list[str] = []
        self.shapes: dict[str, Sequence[Shape]] = {}
        self.first_pose: dict[str, tuple[Sequence[float], Sequence[float]]] = {}
        self.eyes: list[np.ndarray] = []  # camera positions [m] before the framing
        self.peaks: dict[str, float] = {}  # [s] the largest latency, per latency series
        self.framing: Framing | None = None

    def add_camera(self, name: str) -> None:
        if name not in self.cameras:
            self.cameras.append(name)

    def add_peaks(self, values: Mapping[str, np.ndarray]) -> None:
        """Keep the largest value of each latency series in one tick's ``values``."""
        for key in LATENCY:
            if key in values:
                value = float(values[key][0])
                value = 0.0 if value != value else value  # NaN (no input yet) counts as 0
                if value >= self.peaks.get(key, 0.0):
                    self.peaks[key] = value

    def content(self, joint_values: np.ndarray | None = None, duration_s: float | None = None) -> ReviewContent:
        """What the recording holds so far. The first call frames the 3D view on the arm at ``joint_values``
        (the animated joints [rad or m]; None: at zero), the world bodies and the cameras logged until then;
        ``duration_s`` [s] is the session's length once known (the peaks count only then)."""
        if self.framing is None:
            values = {} if joint_values is None else dict(zip(self.animated, map(float, joint_values), strict=False))
            arm = np.array(list(link_origins(self.tree, values).values()))  # (links, 3) [m], the root first
            bodies = [shape_corners(self.shapes[p], *self.first_pose[p]) for p in self.shapes if p in self.first_pose]
            self.framing = Framing.around(np.vstack([arm, *bodies, *(e[None] for e in self.eyes)]), arm[0])
        return ReviewContent(cameras=tuple(self.cameras), series=dict(self.widths), joint_names=self.joint_names,
                             states=dict(self.states), framing=self.framing, duration_s=duration_s,
                             peaks=dict(self.peaks) if duration_s is not None else {}, columns=True,
                             fixed_rows=True)

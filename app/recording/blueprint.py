"""The review layout saved in every recording (what a reviewer sees when the .rrd opens; docs/recording.md).

Left: the 3D scene in the world frame (arm, world bodies, tool path so far, camera frusta with their images),
framed on the arm and the task, above one 2D view per camera and the events table. Right: tabs of time
series (joints, drives, loads, encoders, twist, tool, safety, latency, lights, task, input), one quantity per
plot axis with its unit in the panel title and every series named and coloured (as view overrides: the data
entities hold scalars only; each series is a component of a wide entity, :mod:`app.recording.columns`, which the
SeriesLines visualizer reads through a component mapping). Built from what the recording holds
(:class:`ReviewContent`), so tabs and panels exist only for recorded series.
"""

from __future__ import annotations

import posixpath
from collections.abc import Iterable, Mapping

import rerun as rr
import rerun.blueprint as rrb
from rerun.blueprint.encodings import ComponentSourceKind, TextLogColumn, TimelineColumn, VisualizerComponentMapping

from app.core.errors import ConfigError
from app.recording.arm import WORLD_FRAME
from app.recording.columns import SCALARS, split
from app.recording.content import ReviewContent
from app.recording.series import FIXED, LATENCY, state_entity, unit_of

LEGEND_MARGIN = 0.25  # of the session's length: plotted before t = 0, under the legends
LATENCY_FLOOR_S = 0.02  # [s] the least top of a latency plot's axis
STATE_LINE_WIDTH = 8.0  # [px] width of a state band

PLAIN_TABS = (  # tab -> the standard panels it shows, in order (absent series are left out)
    ("joints", ("/telemetry/joints/q", "/telemetry/joints/qd", "/telemetry/joints/qd_command",
                "/telemetry/joints/qd_estimate")),
    ("drives", ("/telemetry/valves", "/telemetry/hydraulics/pressure", "/telemetry/hydraulics/pressure_measured",
                "/telemetry/hydraulics/flow")),
    ("pump", ("/telemetry/hydraulics/supply",)),
    ("loads", ("/telemetry/joints/torque", "/telemetry/joints/load_rnea", "/telemetry/hydraulics/gripper_force")),
    ("encoders", ("/telemetry/encoders",)),
)
TWISTS = ("/telemetry/command/twist", "/telemetry/tool/twist")
POSE = "/telemetry/tool/pose"
STATES = "/telemetry/states/"  # state bands: Scalars entities of their own (app.recording.series.state_entity)


class _Panels:
    """Makes the time-series panels of one layout for ``content``; all share its time axis."""

    def __init__(self, content: ReviewContent) -> None:
        self.content, self.series, self.axis_x = content, content.series, None
        d = content.duration_s
        if d is not None and d > 0:
            self.axis_x = rrb.TimeAxis(view_range=rrb.TimeRange(
                start=rrb.TimeRangeBoundary.absolute(seconds=-LEGEND_MARGIN * d),
                end=rrb.TimeRangeBoundary.absolute(seconds=d)))

    def lines(self, path: str, visible: list[bool] | None) -> rr.SeriesLines:
        """The series names and colours of ``path`` (the states, for state bands)."""
        states = next((st for p, st in self.content.states.items() if state_entity(p) == path), None)
        if states is not None:
            return rr.SeriesLines.from_fields(names=states.names, colors=states.colours,
                                              widths=[STATE_LINE_WIDTH] * len(states.names))
        series = self.content.describe(path)
        return rr.SeriesLines.from_fields(names=series.names, colors=series.colours, visible_series=visible)

    def plot(self, name: str, paths: Iterable[str], visible: Mapping[str, list[bool]] | None = None,
             y_range: tuple[float, float] | None = None) -> rrb.TimeSeriesView:
        """One panel of the series ``paths`` (only the components marked in ``visible``; a path ending in
        ``/**`` takes every series below it)."""
        paths, visible = list(paths), visible or {}
        if self.content.columns:
            overrides: dict[str, list[rrb.Visualizer]] = {}
            for p in self._below(paths):
                if p.startswith(STATES):  # a state band: an entity of its own (Scalars)
                    overrides.setdefault(p, []).append(self.lines(p, None).visualizer())
                    continue
                entity, component = split(p)
                mapping = VisualizerComponentMapping(SCALARS, ComponentSourceKind.SourceComponent,
                                                     source_component=component,
                                                     selector="[]" if self.content.fixed_rows else None)
                overrides.setdefault(entity, []).append(self.lines(p, visible.get(p)).visualizer(mappings=[mapping]))
            contents, origin = list(overrides), posixpath.commonpath(list(overrides) or ["/"])
        else:  # an older recording: one entity per series
            overrides = {p: self.lines(p, visible.get(p)) for p in paths if not p.endswith("/**")}
            contents = paths
            origin = posixpath.commonpath([p.removesuffix("/**").rsplit("/", 1)[0] or "/" for p in paths])
        return rrb.TimeSeriesView(name=name, origin=origin, contents=contents, overrides=overrides or None,
                                  plot_legend=rrb.PlotLegend(corner="LeftTop"), axis_x=self.axis_x,
                                  axis_y=None if y_range is None else rrb.ScalarAxis(range=y_range))

    def _below(self, paths: list[str]) -> list[str]:
        """``paths`` with each ``prefix/**`` replaced by the recorded series below ``prefix``."""
        out = []
        for p in paths:
            if p.endswith("/**"):
                out += sorted(q for q in self.series if q.startswith(p.removesuffix("**")))
            else:
                out.append(p)
        return out

    def fixed(self, *paths: str) -> list[rrb.View]:
        """The standard panel of each of ``paths`` that was recorded, titled with its quantity and unit."""
        return [self.plot(f"{FIXED[p][0]} [{FIXED[p][1]}]", [p]) for p in paths if p in self.series]

    def latency(self) -> list[rrb.View]:
        """One panel per latency, each from 0 to above its peak once known."""
        peaks = self.content.peaks
        return [self.plot(f"{FIXED[p][0]} [{FIXED[p][1]}]", [p], y_range=None if p not in peaks else
                          (0.0, 1.15 * max(LATENCY_FLOOR_S, peaks[p]))) for p in LATENCY if p in self.series]

    def state(self, path: str, name: str) -> list[rrb.View]:
        """A state index as one named, coloured band per state (its standard panel if not declared)."""
        states = self.content.states.get(path)
        if states is None:
            return self.fixed(path) if path in FIXED else []
        return [self.plot(f"{name} [state]", [state_entity(path)], y_range=(-0.5, len(states.names) - 0.5))]

    def twist(self) -> list[rrb.View]:
        """Commanded against achieved tool speed: linear and angular apart (one quantity per axis)."""
        twists = [p for p in TWISTS if p in self.series]
        if not twists:
            return []
        linear, angular = [True] * 3 + [False] * 3, [False] * 3 + [True] * 3
        return [self.plot("linear tool speed, commanded (light) and achieved [m/s]", twists,
                          dict.fromkeys(twists, linear)),
                self.plot("angular tool speed, commanded (light) and achieved [rad/s]", twists,
                          dict.fromkeys(twists, angular))]

    def tool(self) -> list[rrb.View]:
        pose = [self.plot("tool position [m]", [POSE], {POSE: [True] * 3 + [False] * 4}),
                self.plot("tool orientation quaternion [-]", [POSE], {POSE: [False] * 3 + [True] * 4})]
        return (pose if POSE in self.series else []) + self.fixed("/telemetry/command/enable")

    def safety(self) -> list[rrb.View]:
        views = self.state("/telemetry/resolver/limiter", "safety limiter")
        views += self.fixed("/telemetry/resolver/sigma_min", "/telemetry/resolver/manipulability")
        if "/telemetry/resolver/locked_joints" in self.series:
            views.append(self.plot("joints the resolver locks [index]", ["/telemetry/resolver/locked_joints"]))
        return views

    def lights(self) -> list[rrb.View]:
        views = self.state("/telemetry/lights/interface", "interface light")
        views += self.state("/telemetry/lights/manipulator", "manipulator light")
        return [*views, _log("light changes", "/telemetry/lights", time_column=True)] if views else []

    def inputs(self) -> list[rrb.View]:
        """The driver's raw device state and its counters, one panel per driver."""
        raw = sorted({p.rsplit("/", 1)[0] for p in self.series if p.startswith("/input/")})
        counters = sorted({p.rsplit("/", 1)[0] for p in self.series if p.startswith("/telemetry/driver/")})
        return ([self.plot(f"{p.split('/')[2]} raw input [device units]", [f"{p}/**"]) for p in raw]
                + [self.plot(f"{p.split('/')[3]} counters [count]", [f"{p}/**"]) for p in counters])

    def task(self) -> list[rrb.Container]:
        """The world's description and phases above its progress and each of its details."""
        if "/telemetry/task/progress" not in self.series:
            return []
        plots = [self.plot("task progress [0..1] and object held [0/1]",
                           ["/telemetry/task/progress", "/telemetry/task/held"], y_range=(-0.05, 1.05))]
        for path in sorted(p for p in self.series if p.startswith("/telemetry/task/") and p not in FIXED):
            title, unit = unit_of(path.rsplit("/", 1)[1])
            plots.append(self.plot(f"{title} [{unit}]", [path]))
        about = rrb.Horizontal(rrb.TextDocumentView(name="world", origin="/task/world"),
                               _log("task phases", "/task/phase", time_column=False), column_shares=[3, 2])
        return [about, rrb.Grid(*plots, grid_columns=2)]


def _tabs(content: ReviewContent) -> list[tuple[str, rrb.Container]]:
    panels = _Panels(content)
    tabs = [(name, panels.fixed(*paths)) for name, paths in PLAIN_TABS]
    tabs += [("twist", panels.twist()), ("tool", panels.tool()), ("safety", panels.safety()),
             ("latency", panels.latency()), ("lights", panels.lights()), ("task", panels.task()),
             ("input", panels.inputs())]
    return [(name, rrb.Vertical(*views, name=name, row_shares=[1, 3] if name == "task" else None))
            for name, views in tabs if views]


def _log(name: str, origin: str, time_column: bool) -> rrb.TextLogView:
    """A text log table of level and text, optionally with the time. The viewer's time column is as narrow as
    its header (times from 10 s on are cut), so logs whose text starts with the time leave it out; the entity
    path column is left out too."""
    hidden = ("log_time", "log_tick") if time_column else ("sim_time", "log_time", "log_tick")
    shown = [TimelineColumn("sim_time")] if time_column else []
    return rrb.TextLogView(name=name, origin=origin, columns=rrb.TextLogColumns(
        timeline_columns=shown + [TimelineColumn(t, visible=False) for t in hidden],
        text_log_columns=[TextLogColumn("LogLevel"), TextLogColumn("Body"),
                          TextLogColumn("EntityPath", visible=False)]))


def review_blueprint(content: ReviewContent, active_tab: str | None = None) -> rrb.Blueprint:
    """The review layout for ``content`` (module docstring), showing the tab named ``active_tab`` (None: the
    first, joints)."""
    history = rrb.VisibleTimeRanges(rrb.VisibleTimeRange("sim_time", start=rrb.TimeRangeBoundary.infinite(),
                                                         end=rrb.TimeRangeBoundary.cursor_relative()))
    f = content.framing
    eye = None if f is None else rrb.EyeControls3D(position=f.eye_m, look_target=f.target_m, eye_up=(0.0, 0.0, 1.0))
    scene = rrb.Spatial3DView(name="scene (world frame)", origin="/", contents=["/**"],
                              overrides={"/tool_path": history}, eye_controls=eye,
                              spatial_information=rrb.SpatialInformation(target_frame=WORLD_FRAME))
    left: list[rrb.View | rrb.Container] = [scene]
    if content.cameras:
        left.append(rrb.Horizontal(*(rrb.Spatial2DView(name=f"camera {n}", origin=f"/cameras/{n}/image")
                                     for n in content.cameras)))
    left.append(_log("events", "/events", time_column=False))
    tabs = _tabs(content)
    names = [name for name, _ in tabs]
    if active_tab is not None and active_tab not in names:
        raise ConfigError(f"no tab {active_tab!r} in this recording's layout; choose one of: {', '.join(names)}")
    right = rrb.Tabs(*(tab for _, tab in tabs), active_tab=None if active_tab is None else names.index(active_tab))
    left_column = rrb.Vertical(*left, row_shares=[3, 1.4, 1] if content.cameras else [4, 1])
    return rrb.Blueprint(rrb.Horizontal(left_column, right, column_shares=[1, 1]), collapse_panels=True)


def default_blueprint(cameras: tuple[str, ...] = ()) -> rrb.Blueprint:
    """The review layout before the recording knows its content: the standard series and ``cameras``
    (the recorder sends the layout of what it holds at the first tick)."""
    standard = dict.fromkeys(set(FIXED) - {"/telemetry/latency/video_s"}, 1)
    return review_blueprint(ReviewContent(cameras=tuple(cameras), series=standard, columns=True, fixed_rows=True))


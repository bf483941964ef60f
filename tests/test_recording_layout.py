"""The saved review layout, read back from the recording as the viewer reads it: every plotted series is named
(joint, valve and twist component names) with distinct colours in its panel, every panel title carries a unit,
states are named, the arm keeps its URDF colours, the 3D view's eye sees the arm and the task, and compaction
leaves exactly the session's final layout (older recordings keep theirs)."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from rerun.chunk import RrdReader

from app.core.config import SessionConfig
from app.operator.hooks import build_hooks
from app.recording.columns import join
from app.recording.content import VIEW_FOV_Y_DEG, Framing
from app.recording.read import read_series
from app.recording.repair import compact, stored_layout, verify
from app.recording.series import TWIST
from app.session.loop import Session

JOINTS = ["shoulder_yaw", "shoulder_pitch", "upper_arm_roll", "elbow", "forearm_roll", "wrist_pitch", "wrist_yaw"]


def _session(rrd: Path, world: str = "pin_place", seconds: float = 0.3) -> None:
    cfg = SessionConfig(world=world, actuators="hydraulic", duration_s=seconds, record_path=rrd)
    with Session(cfg, hooks=build_hooks(cfg)) as session:
        session.run()


def _layouts(rrd: Path) -> list[dict]:
    """Per blueprint: view titles by id and, per view, each plotted series' SeriesLines fields (a visualizer
    mapped onto a series component names that series; an unmapped one, its entity's Scalars)."""
    reader = RrdReader(rrd)
    out = []
    for store in reader.blueprints():
        titles: dict[str, str] = {}
        kinds: dict[str, str] = {}
        fields: dict[tuple[str, str, str], dict] = defaultdict(dict)  # (view, entity, visualizer) -> fields
        sources: dict[tuple[str, str, str], str] = {}
        for chunk in reader.stream(store=store):
            batch = chunk.to_record_batch()
            parts = chunk.entity_path.split("/")
            for column in (c for c in batch.schema.names if c.startswith(("ViewBlueprint:", "SeriesLines:",
                                                                          "VisualizerInstruction:component_map"))):
                value = batch.column(column).to_pylist()[0]
                if column == "ViewBlueprint:display_name":
                    titles[parts[2]] = value[0]
                elif column == "ViewBlueprint:class_identifier":
                    kinds[parts[2]] = value[0]
                elif "overrides" in parts and "visualizers" in parts[:-1]:
                    entity = "/" + "/".join(parts[parts.index("overrides") + 1: parts.index("visualizers")])
                    key = (parts[2], entity, parts[-1])
                    if column.startswith("SeriesLines:"):
                        fields[key][column.split(":")[1]] = value
                    else:
                        sources[key] = value[0]["source_component"]
        lines: dict[str, dict[str, dict]] = defaultdict(dict)
        for (view, entity, visualizer), found in fields.items():
            source = sources.get((view, entity, visualizer))
            lines[view][entity if source is None else join(entity, source)] = found
        out.append({"titles": titles, "kinds": kinds, "lines": lines})
    return out


def _widths(rrd: Path) -> dict[str, int]:
    """Values per row of every recorded series (and state band)."""
    return {path: values.shape[1] for path, (_, values) in read_series(rrd).items()}


def test_every_series_is_named_and_coloured_and_every_panel_has_a_unit(tmp_path: Path) -> None:
    rrd = tmp_path / "pin.rrd"
    _session(rrd)
    compact(rrd)
    (layout,) = _layouts(rrd)  # exactly one layout after compaction
    widths = _widths(rrd)
    named = {}
    for view, entities in layout["lines"].items():
        visible_colours = []
        for entity, fields in entities.items():
            names = fields["names"]
            assert len(names) == widths[entity] == len(fields["colors"]), (entity, names)
            named[entity] = names
            shown = fields.get("visible_series") or [True] * len(names)
            visible_colours += [c for c, v in zip(fields["colors"], shown, strict=True) if v]
        assert len(set(visible_colours)) == len(visible_colours), layout["titles"][view]  # distinct in one plot
    assert named["/telemetry/joints/q"] == JOINTS
    assert named["/telemetry/valves"] == named["/telemetry/hydraulics/pressure"] == [*JOINTS, "gripper"]
    assert named["/telemetry/tool/twist"] == list(TWIST)
    assert named["/telemetry/states/lights/interface"] == ["off (dark)", "on (green)", "actuated (orange)",
                                                            "fault (red)"]
    assert named["/telemetry/states/resolver/limiter"][0] == "none"
    plots = [t for v, t in layout["titles"].items() if layout["kinds"][v] == "TimeSeries"]
    assert plots and all(t.endswith("]") and "[" in t for t in plots), plots
    for title in ("load pressure P_L [Pa]", "load flow Q_L [m^3/s]", "gripper force [N]", "task progress [0..1] "
                  "and object held [0/1]", "insertion depth [m]", "interface light [state]", "input to valve [s]"):
        assert title in plots  # one quantity per axis: pressure, flow and force apart; the task and its details
    every_scalar = {e for e in widths if not e.startswith(("/input/", "/telemetry/driver/", "/telemetry/cameras/"))}
    assert every_scalar - set(named) <= {"/telemetry/task/success", "/telemetry/lights/interface",
                                         "/telemetry/lights/manipulator", "/telemetry/resolver/limiter",
                                         "/telemetry/resolver/locked_joint"}  # shown as states, or by the events


def test_the_arm_keeps_its_urdf_colours_and_is_solid(tmp_path: Path) -> None:
    rrd = tmp_path / "arm.rrd"
    _session(rrd, world="empty", seconds=0.05)
    colours, fills = {}, {}
    for chunk in RrdReader(rrd).stream().filter(content="/hmm_arm/visual_geometries/**"):
        batch = chunk.to_record_batch()
        link = chunk.entity_path.split("/")[3]
        if "Boxes3D:colors" in batch.schema.names:
            colours[link] = batch.column("Boxes3D:colors").to_pylist()[0][0]
        if "Boxes3D:fill_mode" in batch.schema.names:
            fills[link] = batch.column("Boxes3D:fill_mode").to_pylist()[0][0]
    assert colours["turret"] == 0xF2A61AFF  # rgba 0.95 0.65 0.1 1, as PyBullet's cameras show it
    assert colours["base"] == 0x666673FF  # 0.4 0.4 0.45 1
    assert set(fills) == set(colours) and set(fills.values()) == {rr.components.FillMode.Solid.value}


def test_the_initial_eye_sees_the_arm_and_every_world_body() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        points = rng.uniform(-3, 3, size=(40, 3)) * rng.uniform(0.2, 2, size=3) + rng.uniform(-5, 5, size=3)
        f = Framing.around(points, points[0])
        eye, look = np.array(f.eye_m), np.array(f.target_m) - np.array(f.eye_m)
        to_points = points - eye
        angles = np.degrees(np.arccos(to_points @ look / np.linalg.norm(to_points, axis=1) / np.linalg.norm(look)))
        assert angles.max() < VIEW_FOV_Y_DEG / 2, angles.max()
        assert f.eye_m[2] > f.target_m[2]  # from above: the floor does not hide the task


def test_compaction_keeps_the_final_layout_only(tmp_path: Path) -> None:
    rrd = tmp_path / "pin.rrd"
    _session(rrd, seconds=0.4)
    assert len(RrdReader(rrd).blueprints()) >= 3  # the saved default, the first tick's, the final one
    compact(rrd)
    assert verify(rrd)[0] and len(RrdReader(rrd).blueprints()) == 1
    assert '"duration_s": 0.4' in stored_layout(rrd)  # the final content, with the session's length
    starts = []
    reader = RrdReader(rrd)
    for chunk in reader.stream(store=reader.blueprints()[0]):
        batch = chunk.to_record_batch()
        if "TimeAxis:view_range" in batch.schema.names:
            starts.append(batch.column("TimeAxis:view_range").to_pylist()[0][0]["start"])
    assert starts and set(starts) == {-100_000_000}  # [ns] a quarter of 0.4 s before t = 0, under the legends


def test_a_recording_without_a_stored_layout_keeps_its_own(tmp_path: Path) -> None:
    rrd = tmp_path / "old.rrd"
    rec = rr.RecordingStream("hmm_teleop")
    rec.save(rrd, default_blueprint=rrb.Blueprint(rrb.TimeSeriesView(origin="/telemetry")))
    rec.send_blueprint(rrb.Blueprint(rrb.TextLogView(origin="/events")))
    for i in range(5):
        rec.set_time("sim_time", duration=0.01 * i)
        rec.log("/telemetry/joints/q", rr.Scalars([0.1 * i]))
    rec.disconnect()
    compact(rrd)
    assert verify(rrd)[0] and stored_layout(rrd) is None and len(RrdReader(rrd).blueprints()) == 2


def test_a_state_index_is_recorded_as_named_bands_where_it_changes(tmp_path: Path) -> None:
    from app.recording.recorder import Recorder
    from tests.conftest import HMM_URDF

    rrd = tmp_path / "states.rrd"
    rec = Recorder(rrd, HMM_URDF, JOINTS, [])
    rec.state_series("/telemetry/lights/interface", ["off", "on", "actuated"], [(60, 60, 60), (0, 200, 60),
                                                                                  (255, 140, 0)])
    states = [1] * 30 + [2] * 40 + [1] * 30  # on, actuated from 0.30 s, on again from 0.70 s
    for i, state in enumerate(states):
        rec.tick(0.01 * i, np.zeros(7), {"/telemetry/lights/interface": np.array([float(state)])})
    rec.close()
    rows = []
    for chunk in RrdReader(rrd).stream().filter(content="/telemetry/states/lights/interface"):
        batch = chunk.to_record_batch()
        if "Scalars:scalars" in batch.schema.names:
            rows += zip(batch.column("sim_time").cast("int64").to_pylist(), batch.column("Scalars:scalars").to_pylist(),
                        strict=True)
    rows.sort(key=lambda r: r[0])
    assert len(rows) == 7  # 2 at the start, 2 per change, 1 at the end: not one per tick
    band = {t: [None if np.isnan(v) else v for v in values] for t, values in rows}
    assert band[300_000_000] == [None, 1.0, 2.0]  # [ns] at the change both bands meet...
    assert band[300_000_001] == [None, None, 2.0]  # ...and the old one stops
    assert band[990_000_000] == [None, 1.0, None]  # the last band runs to the end
    compact(rrd)
    (layout,) = _layouts(rrd)
    assert any(e.get("/telemetry/states/lights/interface", {}).get("names") == ["off", "on", "actuated"]
               for e in layout["lines"].values())

"""What a reviewer sees in the 3D view, checked on the recording's content (no viewer needed): every logged
spatial entity (arm, world bodies, tool path, camera frusta and images) has a transform path to the view's
target frame, for every world, camera configuration and a foreign URDF, and the saved layout targets it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import rerun as rr
from rerun.chunk import RrdReader
from rerun.urdf import UrdfTree

from app.core.config import CameraConfig, SessionConfig
from app.operator.cameras import PRESETS
from app.operator.hooks import build_hooks
from app.recording.arm import WORLD_FRAME
from app.recording.frames import TransformGraph
from app.recording.recorder import Recorder
from app.session.loop import Session
from tests.conftest import IIWA_URDF
from worlds import world_names


def _record(tmp_path: Path, world: str, cameras: str) -> Path:
    settings = CameraConfig(cameras=cameras, render_in="loop", renderer="tiny", size_px=(64, 48))
    rrd = tmp_path / f"{world}.rrd"
    cfg = SessionConfig(world=world, actuators="ideal", duration_s=0.3, record_path=rrd, cameras=settings)
    with Session(cfg, hooks=build_hooks(cfg)) as session:
        session.run()
    return rrd


def _target_frames(rrd: Path) -> set[str]:
    """Every 3D view's target frame in the recording's saved layouts."""
    reader = RrdReader(rrd)
    frames = set()
    for store in reader.blueprints():
        for chunk in reader.stream(store=store):
            batch = chunk.to_record_batch()
            if "SpatialInformation:target_frame" in batch.schema.names:
                frames.update(v[0] for v in batch.column("SpatialInformation:target_frame").to_pylist() if v)
    return frames


@pytest.mark.parametrize("cameras", list(PRESETS))
@pytest.mark.parametrize("world", world_names())
def test_every_entity_reaches_the_views_frame(tmp_path: Path, world: str, cameras: str) -> None:
    rrd = _record(tmp_path, world, cameras)
    graph = TransformGraph.from_rrd(rrd)
    assert graph.unreachable() == {}
    drawn = graph.spatial
    assert any(p.startswith("/hmm_arm/visual_geometries/") for p in drawn)
    assert not any("collision_geometries" in p for p in drawn)  # only the visuals: no overlaid copies
    if world != "empty":
        assert any(p.startswith("/world/") for p in drawn)
    for name in PRESETS[cameras]:
        assert f"/cameras/{name}/image" in drawn
    assert _target_frames(rrd) == {WORLD_FRAME}


def test_a_foreign_urdf_hangs_from_the_world_frame(tmp_path: Path) -> None:
    names = [j.name for j in UrdfTree.from_file_path(IIWA_URDF).joints() if j.joint_type == "revolute"]
    rrd = tmp_path / "iiwa.rrd"
    rec = Recorder(rrd, IIWA_URDF, names, [])
    for i in range(3):
        rec.tick(0.01 * i, np.full(len(names), 0.1 * i), {"/telemetry/joints/q": np.zeros(len(names))})
    rec.close()
    graph = TransformGraph.from_rrd(rrd)
    assert graph.unreachable() == {}
    assert {p for p in graph.spatial if p.startswith("/lbr_iiwa/visual_geometries/")}
    assert graph.root("lbr_iiwa_link_7") == WORLD_FRAME  # through every joint to the root link, then the world


def test_the_check_finds_an_entity_in_a_frame_nothing_joins(tmp_path: Path) -> None:
    rrd = tmp_path / "loose.rrd"
    rec = rr.RecordingStream("frames_test")
    rec.save(rrd)
    rec.log("/arm/link", rr.Boxes3D(half_sizes=[0.1, 0.1, 0.1]), rr.CoordinateFrame("base"), static=True)
    rec.log("/world/box", rr.Boxes3D(half_sizes=[0.1, 0.1, 0.1]), static=True)
    rec.log("/tf", rr.Transform3D(translation=[0, 0, 1], parent_frame="base", child_frame="link_1"), static=True)
    rec.log("/arm/tool", rr.Points3D([[0, 0, 0]]), rr.CoordinateFrame("link_1"), static=True)
    rec.flush()
    rec.disconnect()
    graph = TransformGraph.from_rrd(rrd)
    assert graph.unreachable() == {"/arm/link": "base", "/arm/tool": "base"}  # /world/box hangs from tf#/
    assert graph.unreachable("base") == {"/world/box": WORLD_FRAME}


def test_every_body_and_the_arm_stand_where_they_start_from_t0(tmp_path: Path) -> None:
    rrd = _record(tmp_path, "hoist_chain", "none")  # a chain of moving bodies
    first: dict[str, int] = {}
    for chunk in RrdReader(rrd).stream():
        batch = chunk.to_record_batch()
        moves = {"Transform3D:translation", "Transform3D:quaternion"} & set(batch.schema.names)
        if "sim_time" in batch.schema.names and moves:
            t0 = min(batch.column("sim_time").cast("int64").to_pylist())
            first[chunk.entity_path] = min(first.get(chunk.entity_path, t0), t0)
    moving = [p for p in first if p.startswith("/world/chain/")]
    assert moving and all(first[p] == 0 for p in moving)  # [ns] not only from the first tick on
    arm = [p for p in first if p.startswith("/arm/joint_transforms/")]
    assert len(arm) == 9 and all(first[p] == 0 for p in arm)  # 7 chain joints and 2 fingers, from t = 0


def test_every_arm_row_names_its_frames_and_each_frame_has_one_source(tmp_path: Path) -> None:
    """Rerun takes a transform row's frames from that row alone (a row without them moves the entity's own
    frame, and the arm would stand still in the viewer), and two entities may not both define a link's frame."""
    rrd = _record(tmp_path, "empty", "none")
    sources: dict[str, set[str]] = {}
    rows = 0
    for chunk in RrdReader(rrd).stream():
        batch = chunk.to_record_batch()
        if "Transform3D:child_frame" not in batch.schema.names:
            continue
        children = batch.column("Transform3D:child_frame").to_pylist()
        for child in children:
            if child:
                sources.setdefault(child[0], set()).add(chunk.entity_path)
        if chunk.entity_path.startswith("/arm/joint_transforms/") and "sim_time" in batch.schema.names:
            for name in ("Transform3D:quaternion", "Transform3D:translation"):
                moved = batch.column(name).to_pylist()
                assert all(c for c, m in zip(children, moved, strict=True) if m), chunk.entity_path
            rows += batch.num_rows
    assert rows >= 9 * 30  # every joint, every tick of 0.3 s
    assert {frame: paths for frame, paths in sources.items() if len(paths) > 1} == {}

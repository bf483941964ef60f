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
from app.recording.read import read_series
from app.recording.recorder import Recorder
from app.recording.urdf_kinematics import link_origins, quat_mul, rotate
from app.session.loop import Session
from tests.conftest import HMM_URDF, IIWA_URDF, RAIL_URDF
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
        moves = {"Transform3D:translation", "Transform3D:quaternion", "Transform3D:rotation_axis_angle"}
        if "sim_time" in batch.schema.names and moves & set(batch.schema.names):
            t0 = min(batch.column("sim_time").cast("int64").to_pylist())
            first[chunk.entity_path] = min(first.get(chunk.entity_path, t0), t0)
    moving = [p for p in first if p.startswith("/world/chain/")]
    assert moving and all(first[p] == 0 for p in moving)  # [ns] not only from the first tick on
    arm = [p for p in first if p.startswith("/arm/joint_transforms/")]
    assert len(arm) == 9 and all(first[p] == 0 for p in arm)  # 7 chain joints and 2 fingers, from t = 0
    assert all(p.endswith("/q") for p in arm)  # the joints' motions; their origins are static


# -- the arm as the viewer resolves it ---------------------------------------------------------------------------

def _quat_axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.array([*(axis * np.sin(angle / 2)), np.cos(angle / 2)])


def _transform_rows(rrd: Path) -> dict[str, list[tuple[int | None, dict]]]:
    """Every Transform3D row of the recording: entity -> [(time [ns], None when static; its components)]."""
    names = ("translation", "quaternion", "rotation_axis_angle", "parent_frame", "child_frame")
    rows: dict[str, list[tuple[int | None, dict]]] = {}
    for chunk in RrdReader(rrd).stream():
        batch = chunk.to_record_batch()
        present = [n for n in names if f"Transform3D:{n}" in batch.schema.names]
        if not present:
            continue
        times = (batch.column("sim_time").cast("int64").to_pylist() if "sim_time" in batch.schema.names
                 else [None] * batch.num_rows)
        columns = {n: batch.column(f"Transform3D:{n}").to_pylist() for n in present}
        for i, t in enumerate(times):
            row = {n: columns[n][i][0] for n in present if columns[n][i]}
            if row:
                rows.setdefault(chunk.entity_path, []).append((t, row))
    return rows


def _frame_poses(rows: dict[str, list[tuple[int | None, dict]]], t_ns: int) -> dict[str, tuple]:
    """Each frame's (parent frame, translation, xyzw quaternion) at ``t_ns`` by Rerun's rules: a static row wins,
    else the latest row at or before the time; a row without frames relates its entity's implicit frame to its
    parent entity's; its transform is translation, then the axis-angle rotation, then the quaternion."""
    out = {}
    for entity, entity_rows in rows.items():
        static = [r for t, r in entity_rows if t is None]
        timed = [(t, r) for t, r in entity_rows if t is not None and t <= t_ns]
        if not static and not timed:
            continue
        row = static[-1] if static else max(timed, key=lambda x: x[0])[1]
        child = row.get("child_frame") or f"tf#{entity}"
        parent = row.get("parent_frame") or f"tf#{entity.rsplit('/', 1)[0] or '/'}"
        quat = np.array([0.0, 0.0, 0.0, 1.0])
        if "rotation_axis_angle" in row:
            quat = _quat_axis_angle(row["rotation_axis_angle"]["axis"], row["rotation_axis_angle"]["angle"])
        if "quaternion" in row:
            quat = quat_mul(quat, np.array(row["quaternion"]))
        out[child] = (parent, np.array(row.get("translation", [0.0, 0.0, 0.0])), quat)
    return out


def _world_position(poses: dict[str, tuple], frame: str) -> np.ndarray:
    """The origin of ``frame`` in the world frame (implicit frames without a transform sit on their parent's)."""
    position, quat = np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0])
    while frame != WORLD_FRAME:
        if frame in poses:
            frame, t, q = poses[frame]
        elif frame.startswith("tf#/"):
            frame, t, q = f"tf#{frame[3:].rsplit('/', 1)[0] or '/'}", np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0])
        else:
            raise AssertionError(f"frame {frame} reaches no world frame")
        position, quat = t + rotate(q, position), quat_mul(q, quat)
    return position


@pytest.mark.parametrize("urdf", [HMM_URDF, RAIL_URDF, IIWA_URDF], ids=lambda p: p.stem)
def test_the_recorded_arm_puts_every_link_where_the_urdf_does_and_a_joint_at_rest_gets_no_rows(tmp_path, urdf) -> None:
    """Every link's frame, composed from the recording's transforms as the viewer does it (static origins, the
    joints' motion rows, the links joined to them), is where the URDF's kinematics puts it at each tick (joint
    origins with and without rpy, revolute and prismatic joints); a joint whose value repeats gets no row and
    still stands where its last row put it."""
    tree = UrdfTree.from_file_path(urdf)
    moving = [j for j in tree.joints() if j.joint_type in ("revolute", "prismatic")]
    names = [j.name for j in moving]
    rrd = tmp_path / "arm.rrd"
    rec = Recorder(rrd, urdf, names[:-1], names[-1:])  # the last moving joint as a "finger"
    rng = np.random.default_rng(3)
    values = np.cumsum(rng.normal(scale=0.05, size=(40, len(names))), axis=0)
    values[10:30, 2] = values[10, 2]  # the third joint at rest for 20 ticks
    values[:, -1] = 0.02  # the last joint never moves
    for i, v in enumerate(values):
        rec.tick(0.01 * i, v, {"/telemetry/joints/q": v[:-1]})
    rec.close()
    rows = _transform_rows(rrd)
    assert len(rows[f"/arm/joint_transforms/{names[0]}/q"]) == 40
    assert len(rows[f"/arm/joint_transforms/{names[2]}/q"]) == 40 - 19  # none while at rest
    assert len(rows[f"/arm/joint_transforms/{names[-1]}/q"]) == 1
    assert not any("child_frame" in r for t, r in rows[f"/arm/joint_transforms/{names[1]}/q"])  # the value only
    for i in (0, 5, 15, 29, 39):
        poses = _frame_poses(rows, round(i * 0.01 * 1e9))
        expected = link_origins(tree, dict(zip(names, values[i], strict=True)))
        for link, origin in expected.items():
            np.testing.assert_allclose(_world_position(poses, link), origin, atol=1e-5, err_msg=f"{link} at {i}")
    graph = TransformGraph.from_rrd(rrd)
    assert graph.unreachable() == {}
    assert {graph.root(link) for link in expected} == {WORLD_FRAME}


def test_each_frame_has_one_source(tmp_path: Path) -> None:
    """Two entities may not both define a frame (the viewer would pick one): every named or implicit frame a
    transform joins to its parent is joined by one entity."""
    rrd = _record(tmp_path, "empty", "none")
    sources: dict[str, set[str]] = {}
    for entity, entity_rows in _transform_rows(rrd).items():
        for _, row in entity_rows:
            sources.setdefault(row.get("child_frame") or f"tf#{entity}", set()).add(entity)
    assert {frame: paths for frame, paths in sources.items() if len(paths) > 1} == {}
    assert sources["turret"] == {"/arm/joint_transforms/shoulder_yaw/q/turret"}


def test_a_body_at_rest_gets_no_rows_and_stays_where_it_was(tmp_path: Path) -> None:
    """A moving body's pose is written only when it changes (exactly, in float32): at rest it costs no rows, and
    the latest row before any time is its pose then; the series beside it keep a row every tick."""
    rrd = tmp_path / "bodies.rrd"
    rec = Recorder(rrd, HMM_URDF, [j.name for j in UrdfTree.from_file_path(HMM_URDF).joints()
                                   if j.joint_type == "revolute"], [])
    poses = []
    for i in range(50):
        x = 0.01 * min(i, 20)  # moves for 20 ticks, then rests
        poses.append((x, 0.0, 0.5))
        rec.body_pose("/world/box", 0.01 * i, (x, 0.0, 0.5), (0.0, 0.0, 0.0, 1.0))
        rec.body_pose("/world/still", 0.01 * i, (1.0, 2.0, 0.0), (0.0, 0.0, 0.0, 1.0))
        rec.tick(0.01 * i, np.zeros(7), {"/telemetry/task/progress": np.array([0.0])})
    rec.close()
    rows = _transform_rows(rrd)
    assert len(rows["/world/box"]) == 21 and len(rows["/world/still"]) == 1
    for i in (0, 10, 20, 21, 35, 49):
        frames = _frame_poses(rows, round(i * 0.01 * 1e9))
        np.testing.assert_allclose(_world_position(frames, "tf#/world/box"), poses[i], atol=1e-6)
        np.testing.assert_allclose(_world_position(frames, "tf#/world/still"), (1.0, 2.0, 0.0))
    times, _ = read_series(rrd, ["/telemetry/task/progress"])["/telemetry/task/progress"]
    assert len(times) == 50

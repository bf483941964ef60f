"""Recordings are read back by series path whatever their layout: the columnar one (series as components of a few
wide entities, each row one fixed-size list), the columnar one before that (each row a list of scalars) and the
oldest (one Scalars entity per series); rows without a value stay out, a series that changes its length is refused
with a clear error, and the review layout of an older recording still points at its own entities."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr
from rerun.chunk import RrdReader

from app.core.errors import ConfigError
from app.recording.blueprint import review_blueprint
from app.recording.columns import TelemetryBlock, split, time_column
from app.recording.content import ReviewContent
from app.recording.read import read_series
from app.tools.report import load_sessions


def _old_layout(path: Path, times: np.ndarray, pose: np.ndarray, twist: np.ndarray) -> None:
    """A recording as sessions wrote them before the columnar layout: one Scalars entity per series."""
    rec = rr.RecordingStream("hmm_teleop")
    rec.save(path)
    for entity, values in (("/telemetry/tool/pose", pose), ("/telemetry/tool/twist", twist),
                           ("/telemetry/command/twist", twist)):
        rec.send_columns(entity, indexes=[rr.TimeColumn("sim_time", duration=times)],
                         columns=rr.Scalars.columns(scalars=values))
    rec.flush()
    rec.disconnect()


def test_an_older_recording_reads_by_the_same_paths_and_reports(tmp_path: Path) -> None:
    times = np.arange(50) * 0.01
    pose = np.column_stack([times, 2 * times, np.zeros((50, 4)), np.ones(50)])
    twist = np.column_stack([np.ones(50), np.zeros((50, 5))])
    rrd = tmp_path / "old.rrd"
    _old_layout(rrd, times, pose, twist)
    series = read_series(rrd)
    np.testing.assert_allclose(series["/telemetry/tool/pose"][0], times)
    np.testing.assert_allclose(series["/telemetry/tool/pose"][1], pose)
    (row,) = load_sessions([rrd])
    assert row.series["/telemetry/tool/twist"][1].shape == (50, 6)


def test_the_columnar_layout_keeps_gaps_and_values(tmp_path: Path) -> None:
    block = TelemetryBlock(capacity=20)
    rec = rr.RecordingStream("hmm_teleop")
    rrd = tmp_path / "new.rrd"
    rec.save(rrd)
    rng = np.random.default_rng(1)
    q = rng.normal(size=(30, 7))
    for tick in range(30):
        values = {"/telemetry/joints/q": q[tick], "/input/pad/axes": np.array([tick, -tick], dtype=float)}
        if tick % 3 == 0:  # a series that is there on some ticks only
            values["/telemetry/latency/video_s"] = np.array([0.1 * tick])
        block.add(0.01 * tick, None, values)
        if block.rows == 8:
            for batch in block.take():
                rec.send_record_batch(batch)
    for batch in block.take():
        rec.send_record_batch(batch)
    rec.flush()
    rec.disconnect()
    series = read_series(rrd)
    np.testing.assert_allclose(series["/telemetry/joints/q"][1], q, rtol=1e-6)  # float32
    times, video = series["/telemetry/latency/video_s"]
    np.testing.assert_allclose(times, 0.01 * np.arange(0, 30, 3))
    np.testing.assert_allclose(video[:, 0], 0.1 * np.arange(0, 30, 3), rtol=1e-6)
    assert series["/input/pad/axes"][1][-1].tolist() == [29.0, -29.0]
    assert set(read_series(rrd, ["/telemetry/joints/q"])) == {"/telemetry/joints/q"}


def test_a_series_that_changes_length_or_has_no_name_is_refused() -> None:
    block = TelemetryBlock(capacity=4)
    block.add(0.0, None, {"/telemetry/joints/q": np.zeros(7)})
    block.add(0.01, None, {"/telemetry/joints/q": np.zeros(6)})
    with pytest.raises(ConfigError, match="/telemetry/joints/q had 7 values"):
        block.take()
    with pytest.raises(ConfigError, match="needs a root and a name"):
        split("/telemetry")


def test_an_older_recordings_layout_points_at_its_own_entities() -> None:
    series = {"/telemetry/joints/q": 7, "/telemetry/tool/twist": 6}
    old = review_blueprint(ReviewContent(series=series, joint_names=tuple(f"j{i}" for i in range(7))))
    new = review_blueprint(ReviewContent(series=series, joint_names=tuple(f"j{i}" for i in range(7)), columns=True))
    assert ReviewContent.from_json(ReviewContent(columns=True).to_json()).columns
    assert not ReviewContent.from_json('{"series": {}}').columns  # stored by an older session

    def contents(blueprint: object) -> set[str]:
        found: set[str] = set()
        stack = [blueprint.root_container]
        while stack:
            item = stack.pop()
            stack += list(getattr(item, "contents", None) or [])
            if hasattr(item, "class_identifier") and item.class_identifier == "TimeSeries":
                found.update(str(c) for c in item.contents)
        return found

    assert "/telemetry/joints/q" in contents(old) and "/telemetry" not in contents(old)
    assert "/telemetry" in contents(new) and "/telemetry/joints/q" not in contents(new)


def _list_rows(path: Path, times: np.ndarray, q: np.ndarray) -> None:
    """A recording as sessions wrote the columnar layout before fixed-size rows: each row a list of scalars."""
    meta = {"rerun:kind": "data", "rerun:entity_path": "/telemetry", "rerun:component": "series:joints/q",
            "rerun:archetype": "series"}
    values = pa.ListArray.from_arrays(pa.array(np.arange(len(q) + 1, dtype=np.int32) * q.shape[1]),
                                      pa.array(q.ravel().astype(np.float32)))
    field, column = time_column(np.round(times * 1e9).astype(np.int64))
    batch = pa.RecordBatch.from_arrays([column, values], schema=pa.schema(
        [field, pa.field("/telemetry:series:joints/q", values.type, metadata=meta)]))
    rec = rr.RecordingStream("hmm_teleop")
    rec.save(path)
    rec.send_record_batch(batch)
    rec.flush()
    rec.disconnect()


def test_both_columnar_layouts_read_the_same_and_plot_through_their_own_mapping(tmp_path: Path) -> None:
    times = np.arange(40) * 0.01
    q = np.random.default_rng(2).normal(size=(40, 7))
    _list_rows(tmp_path / "lists.rrd", times, q)
    block = TelemetryBlock(capacity=64)
    for t, row in zip(times, q, strict=True):
        block.add(float(t), None, {"/telemetry/joints/q": row})
    rec = rr.RecordingStream("hmm_teleop")
    rec.save(tmp_path / "fixed.rrd")
    for batch in block.take():
        assert batch.schema.field("/telemetry:series:joints/q").type.value_type == pa.list_(
            pa.field("item", pa.float32(), nullable=False), 7)  # one fixed-size list a row
        rec.send_record_batch(batch)
    rec.flush()
    rec.disconnect()
    old, new = (read_series(tmp_path / name)["/telemetry/joints/q"] for name in ("lists.rrd", "fixed.rrd"))
    np.testing.assert_array_equal(old[0], new[0])
    np.testing.assert_array_equal(old[1], new[1])
    np.testing.assert_allclose(new[1], q, rtol=1e-6)
    # the layout selects a fixed-size row's items; a list of scalars is mapped as it is (older recordings)
    assert not ReviewContent.from_json('{"telemetry": "columns"}').fixed_rows
    assert ReviewContent.from_json(ReviewContent(columns=True, fixed_rows=True).to_json()).fixed_rows
    series = {"/telemetry/joints/q": 7}
    for fixed, selector in ((True, "[]"), (False, None)):
        layout = tmp_path / f"layout_{fixed}.rrd"
        rec = rr.RecordingStream("hmm_teleop")
        rec.save(layout)
        rec.send_blueprint(review_blueprint(ReviewContent(series=series, columns=True, fixed_rows=fixed)))
        rec.flush()
        rec.disconnect()
        assert _selectors(layout) == {selector}


def _selectors(rrd: Path) -> set[str | None]:
    """The selectors of every component mapping in the recording's layouts."""
    reader = RrdReader(rrd)
    found: set[str | None] = set()
    for store in reader.blueprints():
        for chunk in reader.stream(store=store):
            batch = chunk.to_record_batch()
            if "VisualizerInstruction:component_map" in batch.schema.names:
                for row in batch.column("VisualizerInstruction:component_map").to_pylist():
                    found.update(m.get("selector") or None for m in row or [])
    return found


def test_the_blocks_mint_their_own_increasing_row_ids_and_compaction_keeps_them(tmp_path: Path) -> None:
    """Each block's batch names its chunk and row ids (one per entity): ids only grow, never repeat, and an
    entity's consecutive rows differ in their counter only (what keeps them small once compressed)."""
    from app.recording.repair import compact

    block = TelemetryBlock(capacity=64)
    rec = rr.RecordingStream("hmm_teleop")
    rrd = tmp_path / "ids.rrd"
    rec.save(rrd)
    for tick in range(100):
        block.add(0.01 * tick, None, {"/telemetry/joints/q": np.full(7, float(tick)), "/input/pad/axes": np.zeros(2)},
                  {"/world/box": (0.01 * tick, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)})
        if block.rows == 20:
            for batch in block.take():
                rec.send_record_batch(batch)
    rec.flush()
    rec.disconnect()
    compact(rrd)
    ids: dict[str, list[bytes]] = {}
    for chunk in RrdReader(rrd).stream():
        batch = chunk.to_record_batch()
        if "sim_time" in batch.schema.names:
            ids.setdefault(chunk.entity_path, []).extend(batch.column("rerun.controls.RowId").to_pylist())
    assert set(ids) == {"/telemetry", "/input", "/world/box"}
    every = [i for entity_ids in ids.values() for i in entity_ids]
    assert len(set(every)) == len(every) == 300
    for entity_ids in ids.values():
        assert entity_ids == sorted(entity_ids)
        assert len({i[:8] for i in entity_ids}) == 1  # one time: consecutive ids differ in the counter only

"""Per-tick telemetry as columns: where each series is stored, and the block of ticks that is sent as Arrow record
batches, one per entity (the wide series entities, each moving body and arm joint), each naming its chunk and row
ids (:class:`RowIds`); a body or joint gets rows only where its pose or value changed.

A series has a *path* (``/telemetry/joints/q``, the name docs/recording.md and every reader use). It is stored as
the custom component ``series:<rest>`` of the wide entity named by the path's first segment (``/telemetry``,
``/input``, ``/feedback``): ``/telemetry/joints/q`` is ``series:joints/q`` of ``/telemetry``. A few wide entities
instead of one per series make each block a few chunks, not dozens (Rerun's cost and file overhead are per chunk),
and the review layout plots each series by mapping the SeriesLines visualizer's input onto its component (and
its items, selector ``[]``). Each row is one fixed-size list of the series' values: every series column then has
the same list offsets (one item a row), which LZ4 stores once per stretch instead of once per series. Values are
float32 (a 10-bit encoder, 1 Pa in 20 MPa and a micrometre in metres all fit its 24-bit mantissa).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Protocol

import numpy as np
import pyarrow as pa

from app.core.errors import ConfigError
from app.recording.row_ids import ROW_ID_FIELD, RowIds

ARCHETYPE = "series"  # the custom archetype of every series component
SCALARS = "Scalars:scalars"  # Rerun's own scalar component: the SeriesLines input, the older layout's series
TIMELINE = "sim_time"
_TIME_FIELD = pa.field(TIMELINE, pa.duration("ns"), metadata={"rerun:index_name": TIMELINE, "rerun:kind": "index"})


class ArmRows(Protocol):
    """What a block needs of the arm (:class:`app.recording.arm_columns.ArmColumns`)."""

    def columns(self, values: np.ndarray) -> list[tuple[str, np.ndarray, list[pa.Field], list[pa.Array]]]:
        """Per joint entity: (entity, the rows written (T,) bool, fields, columns) for joint values (T, J)."""
        ...


def split(path: str) -> tuple[str, str]:
    """(entity, component) storing the series ``path``: ``/telemetry/joints/q`` -> (``/telemetry``,
    ``series:joints/q``)."""
    root, _, rest = path.lstrip("/").partition("/")
    if not root or not rest:
        raise ConfigError(f"series path {path!r} needs a root and a name, e.g. /telemetry/joints/q")
    return f"/{root}", f"{ARCHETYPE}:{rest}"


def join(entity: str, component: str) -> str | None:
    """The series path stored as ``component`` of ``entity`` (None: not a series component)."""
    prefix = f"{ARCHETYPE}:"
    return f"{entity.rstrip('/')}/{component[len(prefix):]}" if component.startswith(prefix) else None


def component_field(entity: str, component: str, value_type: pa.DataType, archetype: str,
           component_type: str | None = None) -> pa.Field:
    meta = {"rerun:kind": "data", "rerun:entity_path": entity, "rerun:component": component,
            "rerun:archetype": archetype}
    if component_type is not None:
        meta["rerun:component_type"] = component_type
    return pa.field(f"{entity}:{component}", pa.list_(value_type), metadata=meta)


TRANSFORM_ARCHETYPE = "rerun.archetypes.Transform3D"
_VEC = {3: ("Transform3D:translation", "rerun.components.Translation3D"),
        4: ("Transform3D:quaternion", "rerun.components.RotationQuat")}


_ITEMS = {w: pa.list_(pa.field("item", pa.float32(), nullable=False), w) for w in (3, 4)}
TRANSFORM_FIELDS: dict[tuple[str, int], pa.Field] = {}


def transform_columns(entity: str, *parts: np.ndarray, present: np.ndarray | None = None
                      ) -> tuple[list[pa.Field], list[pa.Array]]:
    """Transform3D columns of ``entity``, one transform per row: each of ``parts`` is a translation (N, 3) [m] or
    an xyzw quaternion (N, 4); null where ``present`` is False."""
    fields, arrays = [], []
    for part in parts:
        width = part.shape[1]
        field = TRANSFORM_FIELDS.get((entity, width))
        if field is None:
            component, component_type = _VEC[width]
            field = TRANSFORM_FIELDS[entity, width] = component_field(entity, component, _ITEMS[width],
                                                                      TRANSFORM_ARCHETYPE, component_type)
        fields.append(field)
        item = _ITEMS[width]
        flat = pa.array(np.ascontiguousarray(part, dtype=np.float32).ravel())
        arrays.append(list_column(len(part), 1, pa.FixedSizeListArray.from_arrays(flat, type=item), present))
    return fields, arrays


def time_column(times_ns: np.ndarray) -> tuple[pa.Field, pa.Array]:
    """The ``sim_time`` index column of times [ns] (int64)."""
    return _TIME_FIELD, pa.array(np.asarray(times_ns, dtype=np.int64), type=pa.duration("ns"))


class TelemetryBlock:
    """Up to ``capacity`` ticks of series rows, arm joint values and moving-body poses, sent as record batches (one
    per entity).

    A tick costs one list append; :meth:`take` stacks each series' rows (one float32 column per series) when
    the block is sent.

    Args:
        capacity: most ticks a block holds (the recorder sends it before it fills).
        arm: the arm's joint transforms, written from the rows' joint values where they changed (None: no arm).
        widths: where the values per row of every series seen are kept (default: a new dict); the recorder
            passes its layout's, so the series are found once.
    """

    def __init__(self, capacity: int, arm: ArmRows | None = None, widths: dict[str, int] | None = None) -> None:
        if capacity < 1:
            raise ConfigError(f"a telemetry block needs room for at least one tick, got {capacity}")
        self.capacity = capacity
        self.arm = arm
        self._joints: list[np.ndarray] = []
        self._times_s: list[float] = []
        self._rows: list[Mapping[str, np.ndarray]] = []
        self._poses: list[Mapping[str, Sequence[float]]] = []
        self.widths: dict[str, int] = {} if widths is None else widths  # values per row of every series seen
        self._fields: dict[str, tuple[str, pa.Field]] = {}  # series path -> (its entity, its column's field)
        self._schemas: dict[tuple[str, ...], pa.Schema] = {}
        self._last_pose: dict[str, np.ndarray] = {}  # entity -> its last pose written (float32 (7,))
        self.row_ids = RowIds()

    @property
    def rows(self) -> int:
        return len(self._rows)

    @property
    def start_s(self) -> float | None:
        """Time [s] of the block's first row (None: empty)."""
        return self._times_s[0] if self._times_s else None

    @property
    def full(self) -> bool:
        return len(self._rows) >= self.capacity

    def add(self, time_s: float, joint_values: np.ndarray | None, values: Mapping[str, np.ndarray],
            poses: Mapping[str, Sequence[float]] | None = None) -> None:
        """Keep one tick at ``time_s`` [s]: the arm's ``joint_values`` (the animated joints [rad or m]; None: no
        arm row), ``values``
        (path -> 1-D array, fixed length per path) and body ``poses`` (entity -> position (3,) [m] then xyzw
        quaternion (4,)). The values are not copied: the caller hands over fresh arrays each tick."""
        for path in values.keys() - self.widths.keys():
            split(path)  # a path the layout cannot store is refused at once
            self.widths[path] = len(values[path])
        self._times_s.append(time_s)
        self._joints.append(joint_values)
        self._rows.append(values)
        self._poses.append(poses or {})

    def take(self) -> list[pa.RecordBatch]:
        """The block's rows (arm, series, body poses) as record batches, one per entity (none when empty), and an
        empty block for the next ticks. An arm joint or body gets only the rows where its value or pose changed
        (exactly), so at rest it costs no rows at all; each batch carries its own row ids
        (:class:`RowIds`)."""
        rows, poses, n = self._rows, self._poses, len(self._rows)
        if n == 0:
            return []
        times_ns = np.round(np.asarray(self._times_s) * 1e9).astype(np.int64)
        groups: dict[str, tuple[np.ndarray | None, list[pa.Field], list[pa.Array]]] = {}  # entity -> rows kept

        def add(entity: str, keep: np.ndarray | None, more_fields: list[pa.Field], more_arrays: list[pa.Array]) -> None:
            if keep is not None and keep.all():
                keep = None
            if keep is None or keep.any():
                group = groups.setdefault(entity, (keep, [], []))
                group[1].extend(more_fields)
                group[2].extend(more_arrays)

        keys = rows[0].keys()
        uniform = all(r.keys() == keys for r in rows)
        paths = list(keys) if uniform else list(dict.fromkeys(k for r in rows for k in r))
        widths = [self.widths[p] for p in paths]
        if uniform:  # every row holds every series: one concatenation, one Arrow array, a slice per series
            parts = [r[p] for p in paths for r in rows]
        else:
            parts = [r.get(p, np.zeros(w)) for p, w in zip(paths, widths, strict=True) for r in rows]
        sizes = np.fromiter(map(len, parts), dtype=np.int64, count=len(parts))
        expected = np.repeat(widths, n)
        if not np.array_equal(sizes, expected):
            bad = paths[int(np.flatnonzero(sizes != expected)[0]) // n]
            raise ConfigError(f"series {bad} had {self.widths[bad]} values per tick and then another length; a "
                              "series keeps one length (log another path for other values)")
        flat = pa.array(np.concatenate(parts).astype(np.float32)) if parts else None
        start = 0
        for path, width in zip(paths, widths, strict=True):
            present = None if uniform else np.array([path in r for r in rows])
            entity, field = self._field(path, width)
            values = pa.FixedSizeListArray.from_arrays(flat.slice(start, n * width), type=field.type.value_type)
            add(entity, None, [field], [list_column(n, 1, values, present)])
            start += n * width
        for entity in dict.fromkeys(e for p in poses for e in p):
            present = np.array([entity in p for p in poses])
            pose = np.array([p[entity] for p in poses if entity in p], dtype=np.float32)  # (k, 7)
            changed = changed_rows(pose, self._last_pose.get(entity))
            self._last_pose[entity] = pose[-1]
            add(entity, _within(present, changed), *transform_columns(entity, pose[changed, :3], pose[changed, 3:]))
        if self.arm is not None and any(q is not None for q in self._joints):
            present = np.array([q is not None for q in self._joints])
            values = np.vstack([q for q in self._joints if q is not None])
            for entity, changed, more_fields, more_arrays in self.arm.columns(values):
                add(entity, _within(present, changed), more_fields, more_arrays)
        self._times_s, self._joints, self._rows, self._poses = [], [], [], []
        batches = []
        field, every = time_column(times_ns)
        for entity, (keep, fields, arrays) in groups.items():
            times = every if keep is None else time_column(times_ns[keep])[1]
            key = (entity, *(f.name for f in fields))
            schema = self._schemas.get(key)
            if schema is None:  # a schema with metadata costs more than the batch, and the set rarely changes
                schema = self._schemas[key] = pa.schema([ROW_ID_FIELD, field, *fields])
            ids = self.row_ids.take(len(times))
            metadata = {"rerun:id": self.row_ids.chunk_id(), "rerun:entity_path": entity}
            batches.append(pa.RecordBatch.from_arrays([ids, times, *arrays], schema=schema.with_metadata(metadata)))
        return batches

    def _field(self, path: str, width: int) -> tuple[str, pa.Field]:
        """The entity storing series ``path`` and the field of its column (made once per path)."""
        found = self._fields.get(path)
        if found is None:
            entity, component = split(path)
            row = pa.list_(pa.field("item", pa.float32(), nullable=False), width)  # one fixed-size list per row
            found = self._fields[path] = (entity, component_field(entity, component, row, ARCHETYPE))
        return found


def _within(present: np.ndarray, changed: np.ndarray) -> np.ndarray:
    """The block's rows (T,) kept: ``changed`` (one per row where ``present``) spread over the ``present`` rows."""
    keep = present.copy()
    keep[present] = changed
    return keep


def changed_rows(values: np.ndarray, last: np.ndarray | None) -> np.ndarray:
    """Which rows of ``values`` (T, k) differ from the row before (the first: from ``last``, (k,) or None)."""
    before = np.empty_like(values)
    before[1:] = values[:-1]
    if last is None:
        before[0] = np.nan  # the first row is always written
    else:
        before[0] = last
    return (values != before).any(axis=1)


_OFFSETS: dict[tuple[int, int], pa.Array] = {}


def list_column(n: int, width: int, flat: pa.Array, present: np.ndarray | None = None) -> pa.ListArray:
    """A list column of ``n`` rows of ``width`` items of ``flat``, null where ``present`` is False."""
    offsets = _OFFSETS.get((n, width))
    if offsets is None:
        offsets = _OFFSETS[n, width] = pa.array(np.arange(n + 1, dtype=np.int32) * width)
    if present is None or present.all():
        return pa.ListArray.from_arrays(offsets, flat)
    return pa.ListArray.from_arrays(offsets, flat, mask=pa.array(~present))

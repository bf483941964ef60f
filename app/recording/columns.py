"""Per-tick telemetry as columns: where each series is stored, and the preallocated block of ticks that is sent
as one Arrow record batch (one ``send_record_batch`` call per block for every series and moving body).

A series has a *path* (``/telemetry/joints/q``, the name docs/recording.md and every reader use). It is stored as
the custom component ``series:<rest>`` of the wide entity named by the path's first segment (``/telemetry``,
``/input``, ``/feedback``): ``/telemetry/joints/q`` is ``series:joints/q`` of ``/telemetry``. A few wide entities
instead of one per series make each block a few chunks, not dozens (Rerun's cost and file overhead are per chunk),
and the review layout plots each series by mapping the SeriesLines visualizer's input onto its component.
Values are float32 (a 10-bit encoder, 1 Pa in 20 MPa and a micrometre in metres all fit its 24-bit mantissa).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pyarrow as pa

from app.core.errors import ConfigError
from app.recording.urdf_kinematics import JointKinematics

ARCHETYPE = "series"  # the custom archetype of every series component
SCALARS = "Scalars:scalars"  # Rerun's own scalar component: the SeriesLines input, the older layout's series
TIMELINE = "sim_time"
_TIME_FIELD = pa.field(TIMELINE, pa.duration("ns"), metadata={"rerun:index_name": TIMELINE, "rerun:kind": "index"})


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


def _field(entity: str, component: str, value_type: pa.DataType, archetype: str,
           component_type: str | None = None) -> pa.Field:
    meta = {"rerun:kind": "data", "rerun:entity_path": entity, "rerun:component": component,
            "rerun:archetype": archetype}
    if component_type is not None:
        meta["rerun:component_type"] = component_type
    return pa.field(f"{entity}:{component}", pa.list_(value_type), metadata=meta)


_TRANSFORM = "rerun.archetypes.Transform3D"
_VEC = {3: ("Transform3D:translation", "rerun.components.Translation3D"),
        4: ("Transform3D:quaternion", "rerun.components.RotationQuat")}


_ITEMS = {w: pa.list_(pa.field("item", pa.float32(), nullable=False), w) for w in (3, 4)}
_TRANSFORM_FIELDS: dict[tuple[str, int], pa.Field] = {}


def transform_columns(entity: str, *parts: np.ndarray, present: np.ndarray | None = None
                      ) -> tuple[list[pa.Field], list[pa.Array]]:
    """Transform3D columns of ``entity``, one transform per row: each of ``parts`` is a translation (N, 3) [m] or
    an xyzw quaternion (N, 4); null where ``present`` is False."""
    fields, arrays = [], []
    for part in parts:
        width = part.shape[1]
        field = _TRANSFORM_FIELDS.get((entity, width))
        if field is None:
            component, component_type = _VEC[width]
            field = _TRANSFORM_FIELDS[entity, width] = _field(entity, component, _ITEMS[width], _TRANSFORM,
                                                              component_type)
        fields.append(field)
        item = _ITEMS[width]
        flat = pa.array(np.ascontiguousarray(part, dtype=np.float32).ravel())
        arrays.append(_lists(len(part), 1, pa.FixedSizeListArray.from_arrays(flat, type=item), present))
    return fields, arrays


def time_column(times_ns: np.ndarray) -> tuple[pa.Field, pa.Array]:
    """The ``sim_time`` index column of times [ns] (int64)."""
    return _TIME_FIELD, pa.array(times_ns, type=pa.int64()).cast(pa.duration("ns"))


class TelemetryBlock:
    """Up to ``capacity`` ticks of series rows and moving-body poses, sent as one record batch.

    A tick costs one list append; :meth:`take` stacks each series' rows (one float32 column per series) when
    the block is sent.

    Args:
        capacity: most ticks a block holds (the recorder sends it before it fills).
        arm: the arm's joint transforms, written for every row from its joint values (None: no arm).
        widths: where the values per row of every series seen are kept (default: a new dict); the recorder
            passes its layout's, so the series are found once.
    """

    def __init__(self, capacity: int, arm: ArmColumns | None = None, widths: dict[str, int] | None = None) -> None:
        if capacity < 1:
            raise ConfigError(f"a telemetry block needs room for at least one tick, got {capacity}")
        self.capacity = capacity
        self.arm = arm
        self._joints: list[np.ndarray] = []
        self._times_s: list[float] = []
        self._rows: list[Mapping[str, np.ndarray]] = []
        self._poses: list[Mapping[str, Sequence[float]]] = []
        self.widths: dict[str, int] = {} if widths is None else widths  # values per row of every series seen
        self._fields: dict[str, pa.Field] = {}
        self._schemas: dict[tuple[str, ...], pa.Schema] = {}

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

    def take(self) -> pa.RecordBatch | None:
        """The block's rows (arm, series, body poses) as one record batch (None when empty), and an empty block
        for the next ticks."""
        rows, poses, n = self._rows, self._poses, len(self._rows)
        if n == 0:
            return None
        field, times = time_column(np.round(np.asarray(self._times_s) * 1e9).astype(np.int64))
        fields, arrays = [field], [times]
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
            fields.append(self._field(path))
            arrays.append(_lists(n, width, flat.slice(start, n * width), present))
            start += n * width
        for entity in dict.fromkeys(e for p in poses for e in p):
            present = np.array([entity in p for p in poses])
            pose = np.array([p.get(entity, _REST) for p in poses], dtype=np.float32)  # (n, 7)
            more_fields, more_arrays = transform_columns(entity, pose[:, :3], pose[:, 3:], present=present)
            fields += more_fields
            arrays += more_arrays
        if self.arm is not None and any(q is not None for q in self._joints):
            present = np.array([q is not None for q in self._joints])
            rest = np.zeros(self.arm.kinematics.count)
            more_fields, more_arrays = self.arm.columns(np.vstack([rest if q is None else q for q in self._joints]),
                                                        None if present.all() else present)
            fields += more_fields
            arrays += more_arrays
        self._times_s, self._joints, self._rows, self._poses = [], [], [], []
        key = tuple(f.name for f in fields)
        schema = self._schemas.get(key)
        if schema is None:  # a schema with metadata costs more than the batch, and the set rarely changes
            schema = self._schemas[key] = pa.schema(fields)
        return pa.RecordBatch.from_arrays(arrays, schema=schema) if len(fields) > 1 else None

    def _field(self, path: str) -> pa.Field:
        field = self._fields.get(path)
        if field is None:
            entity, component = split(path)
            field = self._fields[path] = _field(entity, component, pa.float32(), ARCHETYPE)
        return field


def frame_columns(entity: str, parent: str, child: str, n: int, present: np.ndarray | None = None
                  ) -> tuple[list[pa.Field], list[pa.Array]]:
    """The Transform3D ``parent_frame`` and ``child_frame`` columns of ``entity`` for ``n`` rows, null where
    ``present`` is False (Rerun takes a row's frames from that row only, so every row names them)."""
    fields, arrays = [], []
    for component, frame in (("Transform3D:parent_frame", parent), ("Transform3D:child_frame", child)):
        field = _TRANSFORM_FIELDS.get((entity, component))
        if field is None:
            field = _TRANSFORM_FIELDS[entity, component] = _field(entity, component, pa.string(), _TRANSFORM,
                                                                  "rerun.components.TransformFrameId")
        flat = _FRAMES.get((frame, n))
        if flat is None:
            flat = _FRAMES[frame, n] = pa.array([frame] * n, type=pa.string())
        fields.append(field)
        arrays.append(_lists(n, 1, flat, present))
    return fields, arrays


_FRAMES: dict[tuple[str, int], pa.Array] = {}


class ArmColumns:
    """The arm's joint transforms, one entity per animated joint (``<root>/<joint>``): every row holds the whole
    transform, its translation, quaternion and frames (Rerun resolves a row's frames from that row alone: a
    quaternion logged without them would move the entity's own frame, not the link). Constant columns cost little
    once compressed. :meth:`static` gives the joints that are not animated (the tool frame), logged once."""

    def __init__(self, kinematics: JointKinematics, names: Sequence[str], root: str) -> None:
        self.kinematics = kinematics
        self.entities = [f"{root}/{name}" for name in names]

    def static(self) -> list[tuple[str, dict[str, object]]]:
        """(entity, Transform3D fields) of each joint's whole transform at zero: to log once, statically, for
        joints that are not animated (a fixed joint's value is ignored)."""
        k = self.kinematics
        translation, quat = k.transforms(np.zeros((1, k.count)))
        return [(entity, {"parent_frame": k.parents[j], "child_frame": k.children[j], "quaternion": quat[0, j],
                          "translation": translation[0, j]}) for j, entity in enumerate(self.entities)]

    def columns(self, values: np.ndarray, present: np.ndarray | None) -> tuple[list[pa.Field], list[pa.Array]]:
        """Every joint's transform for joint values (T, J) [rad or m], null where not ``present``."""
        k = self.kinematics
        translation, quat = k.transforms(values)  # (T, J, 3), (T, J, 4)
        fields, arrays = [], []
        for j, entity in enumerate(self.entities):
            for more_fields, more_arrays in (transform_columns(entity, translation[:, j], quat[:, j], present=present),
                                             frame_columns(entity, k.parents[j], k.children[j], len(values), present)):
                fields += more_fields
                arrays += more_arrays
        return fields, arrays


_REST = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)  # a pose for rows without one (masked)
_OFFSETS: dict[tuple[int, int], pa.Array] = {}


def _lists(n: int, width: int, flat: pa.Array, present: np.ndarray | None = None) -> pa.ListArray:
    """A list column of ``n`` rows of ``width`` items of ``flat``, null where ``present`` is False."""
    offsets = _OFFSETS.get((n, width))
    if offsets is None:
        offsets = _OFFSETS[n, width] = pa.array(np.arange(n + 1, dtype=np.int32) * width)
    if present is None or present.all():
        return pa.ListArray.from_arrays(offsets, flat)
    return pa.ListArray.from_arrays(offsets, flat, mask=pa.array(~present))

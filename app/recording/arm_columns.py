"""The arm's joint transforms as columns of the recorder's blocks: per animated joint a static origin, a motion
entity holding only the joint's value and a static join to its child link (see :class:`ArmColumns`)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pyarrow as pa

from app.recording.columns import (
    TRANSFORM_ARCHETYPE,
    TRANSFORM_FIELDS,
    changed_rows,
    component_field,
    list_column,
    transform_columns,
)
from app.recording.urdf_kinematics import JointKinematics


def axis_angle_columns(entity: str, axis: np.ndarray, angles: np.ndarray) -> tuple[list[pa.Field], list[pa.Array]]:
    """The Transform3D ``rotation_axis_angle`` column of ``entity``: a rotation by each of ``angles`` (N,) [rad]
    about ``axis`` (3,)."""
    field = TRANSFORM_FIELDS.get((entity, "axis_angle"))
    if field is None:
        field = TRANSFORM_FIELDS[entity, "axis_angle"] = component_field(
            entity, "Transform3D:rotation_axis_angle", _AXIS_ANGLE, TRANSFORM_ARCHETYPE,
            "rerun.components.RotationAxisAngle")
    n = len(angles)
    axes = pa.FixedSizeListArray.from_arrays(pa.array(np.tile(np.asarray(axis, dtype=np.float32), n)),
                                             type=_AXIS_ANGLE.field("axis").type)
    values = pa.StructArray.from_arrays([axes, pa.array(np.asarray(angles, dtype=np.float32))],
                                        fields=list(_AXIS_ANGLE))
    return [field], [list_column(n, 1, values)]


_AXIS_ANGLE = pa.struct([pa.field("axis", pa.list_(pa.field("item", pa.float32(), nullable=False), 3), nullable=False),
                         pa.field("angle", pa.float32(), nullable=False)])


class ArmColumns:
    """The arm's joint transforms, three entities per animated joint under ``<root>/<joint>``:

    - ``<root>/<joint>``: the joint's origin in its parent link's frame (static; parent frame: the parent link),
    - ``<root>/<joint>/q``: the joint's motion at each recorded tick, its value only: a rotation about the
      joint axis (revolute) or a translation along it (prismatic), in the implicit frame of the entity (a row
      names no frames, so it moves ``tf#<root>/<joint>/q`` against ``tf#<root>/<joint>``),
    - ``<root>/<joint>/q/<child link>``: joins the child link's frame to that motion (static, identity).

    So a row is a few bytes, and a joint whose value repeats exactly gets no row (Rerun's latest-at keeps the
    last one). :meth:`static` gives the joints that are not animated (the tool frame), logged once as a whole
    transform from the parent link's frame to the child link's.
    """

    def __init__(self, kinematics: JointKinematics, names: Sequence[str], root: str) -> None:
        self.kinematics = kinematics
        self.entities = [f"{root}/{name}" for name in names]
        self.motions = [f"{entity}/q" for entity in self.entities]
        self._last: np.ndarray | None = None  # the last joint values written (float32 (J,))

    def static(self) -> list[tuple[str, dict[str, object]]]:
        """(entity, Transform3D fields) of each joint's whole transform at zero: to log once, statically, for
        joints that are not animated (a fixed joint's value is ignored)."""
        k = self.kinematics
        translation, quat = k.transforms(np.zeros((1, k.count)))
        return [(entity, {"parent_frame": k.parents[j], "child_frame": k.children[j], "quaternion": quat[0, j],
                          "translation": translation[0, j]}) for j, entity in enumerate(self.entities)]

    def frames(self) -> list[tuple[str, dict[str, object]]]:
        """(entity, Transform3D fields) to log once, statically, for animated joints: each joint's origin (from
        its parent link's frame) and the join of its child link's frame to its motion."""
        k = self.kinematics
        out: list[tuple[str, dict[str, object]]] = []
        for j, (entity, motion) in enumerate(zip(self.entities, self.motions, strict=True)):
            out.append((entity, {"parent_frame": k.parents[j], "child_frame": f"tf#{entity}",
                                 "translation": k.origin[j], "quaternion": k.origin_quat[j]}))
            out.append((f"{motion}/{k.children[j]}", {"parent_frame": f"tf#{motion}", "child_frame": k.children[j]}))
        return out

    def columns(self, values: np.ndarray) -> list[tuple[str, np.ndarray, list[pa.Field], list[pa.Array]]]:
        """Per joint, for joint values (T, J) [rad or m]: (its motion entity, the rows written (T,) bool: those
        whose value differs from the one before, fields, columns of those rows)."""
        k = self.kinematics
        values = np.where(k.moving, values, 0.0).astype(np.float32)
        out = []
        for j, motion in enumerate(self.motions):
            changed = changed_rows(values[:, j:j + 1], None if self._last is None else self._last[j:j + 1])
            if not changed.any():
                continue
            kept = values[changed, j]
            if k.prismatic[j]:
                out.append((motion, changed, *transform_columns(motion, kept[:, None] * k.axis[j].astype(np.float32))))
            else:
                out.append((motion, changed, *axis_angle_columns(motion, k.axis[j], kept)))
        self._last = values[-1]
        return out

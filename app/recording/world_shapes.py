"""World bodies' primitives (``worlds.primitives.Shape``) as Rerun archetypes, and their extent for framing."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import rerun as rr

from app.recording.urdf_kinematics import rotate

if TYPE_CHECKING:
    from worlds.primitives import Shape

GROUPS = (("box", "boxes"), ("cylinder", "cylinders"), ("capsule", "capsules"))  # (shape kind, child entity)


def shape_archetypes(shapes: Sequence[Shape]) -> list[tuple[str, rr.AsComponents]]:
    """(child entity name, archetype) per shape kind present, in the body frame, solid and in the shapes' RGBA."""
    out: list[tuple[str, rr.AsComponents]] = []
    for kind, group in GROUPS:
        items = [s for s in shapes if s.kind == kind]
        if not items:
            continue
        centres = np.array([s.position for s in items])  # (k, 3) [m]
        quats = np.array([s.quaternion for s in items])  # (k, 4) xyzw
        colours = np.array([s.rgba for s in items])  # (k, 4) in [0, 1]
        if kind == "box":
            archetype = rr.Boxes3D(centers=centres, half_sizes=[s.size for s in items], quaternions=quats,
                                   colors=colours, fill_mode="solid")
        elif kind == "cylinder":
            archetype = rr.Cylinders3D(lengths=[s.size[1] for s in items], radii=[s.size[0] for s in items],
                                       centers=centres, quaternions=quats, colors=colours, fill_mode="solid")
        else:  # Rerun's capsule starts at one end sphere's centre and runs along its +z
            ends = centres - rotate(quats, np.array([[0.0, 0.0, s.size[1] / 2] for s in items]))
            archetype = rr.Capsules3D(lengths=[s.size[1] for s in items], radii=[s.size[0] for s in items],
                                      translations=ends, quaternions=quats, colors=colours, fill_mode="solid")
        out.append((group, archetype))
    return out


def shape_corners(shapes: Sequence[Shape], position: Sequence[float], quaternion: Sequence[float]) -> np.ndarray:
    """Points (8 k, 3) [m] in the world bounding every shape of a body at ``position``, ``quaternion`` (xyzw)."""
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)  # (8, 3)
    points = []
    for s in shapes:
        half = np.array(s.size) if s.kind == "box" else np.array([s.size[0], s.size[0],
                                                                   s.size[1] / 2 + s.size[0]])
        local = rotate(np.asarray(s.quaternion, float), signs * half) + np.asarray(s.position, float)
        points.append(rotate(np.asarray(quaternion, float), local) + np.asarray(position, float))
    return np.vstack(points) if points else np.zeros((0, 3))

"""The arm in the recording: its URDF's visual geometry in the URDF's own colours, joined to the world frame.

Rerun's URDF loader logs the visual *and* the collision geometry of every link at the same poses (drawn on top
of each other they look pale and see-through) and reads URDF colours as linear, so orange turns pale yellow.
Here the collision geometry is left out, every visual keeps the URDF's RGBA as the camera images show it, and
the root link's named frame hangs from the world frame ``tf#/`` (the arm's base sits at the world origin,
as PyBullet loads it), so world bodies, cameras and the arm share one transform tree.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import rerun as rr
from rerun.urdf import UrdfTree

WORLD_FRAME = "tf#/"  # the implicit frame of the root entity "/": the 3D view's target frame
ARM_ROOT_ENTITY = "/arm/root"  # holds the static transform world -> the URDF's root link
STATIC_JOINTS = "/tf_static"  # where Rerun's URDF loader puts every joint's transform at zero (left out here)
# URDF boxes, cylinders and spheres are coloured with ``colors`` (and drawn solid); meshes with ``albedo_factor``
COLOURED = {"Boxes3D": rr.Boxes3D, "Cylinders3D": rr.Cylinders3D, "Ellipsoids3D": rr.Ellipsoids3D}
MESHES = {"Asset3D": rr.Asset3D, "Mesh3D": rr.Mesh3D}


@dataclass(frozen=True)
class ArmInRecording:
    """What the recording holds of the arm: the URDF tree, its entity (``/<robot name>``), root link frame."""

    tree: UrdfTree
    entity: str
    root_link: str


def visual_colours(urdf_path: Path) -> dict[str, list[tuple[int, int, int, int]]]:
    """RGBA (0..255) of each link's visuals in URDF order, from inline or named ``<material>`` colours."""
    root = ET.parse(urdf_path).getroot()
    named = {m.get("name"): m.find("color") for m in root.findall("material")}
    out: dict[str, list[tuple[int, int, int, int]]] = {}
    for link in root.findall("link"):
        colours = []
        for visual in link.findall("visual"):
            material = visual.find("material")
            colour = None if material is None else material.find("color")
            if colour is None and material is not None:
                colour = named.get(material.get("name"))
            rgba = (0.8, 0.8, 0.8, 1.0) if colour is None else tuple(float(v) for v in colour.get("rgba").split())
            colours.append(tuple(round(255 * min(max(v, 0.0), 1.0)) for v in rgba))
        out[link.get("name")] = colours
    return out


def log_arm(rec: rr.RecordingStream, urdf_path: Path) -> ArmInRecording:
    """Log the arm's visual geometry (static) and join its root to the world; the joints' transforms are left to
    the caller (the recorder logs every joint, animated or not, on an entity of its own)."""
    tree = UrdfTree.from_file_path(urdf_path)
    entity = f"/{tree.name}"
    kinds: dict[str, str] = {}
    chunks = []
    for chunk in tree.stream():
        if chunk.entity_path.startswith(f"{entity}/collision_geometries") or chunk.entity_path == STATIC_JOINTS:
            continue  # the joints' transforms are the recorder's (two static sources of one frame conflict)
        for name in chunk.to_record_batch().schema.names:
            archetype = name.split(":")[0]
            if archetype in COLOURED or archetype in MESHES:
                kinds[chunk.entity_path] = archetype
        chunks.append(chunk)
    rec.send_chunks(chunks)
    colours = visual_colours(urdf_path)
    for link, rgbas in colours.items():
        for path, rgba in zip(tree.get_visual_geometry_paths(link), rgbas, strict=False):
            kind = kinds.get(path)
            if kind in COLOURED:  # solid: the loader's default fill draws see-through faces with bright edges
                rec.log(path, COLOURED[kind].from_fields(colors=[rgba], fill_mode="solid"), static=True)
            elif kind in MESHES:
                rec.log(path, MESHES[kind].from_fields(albedo_factor=rgba), static=True)
    root = tree.root_link().name
    rec.log(ARM_ROOT_ENTITY, rr.Transform3D(translation=[0.0, 0.0, 0.0], parent_frame=WORLD_FRAME,
                                            child_frame=root), static=True)
    return ArmInRecording(tree, entity, root)

"""The recording's transform graph, checked without the viewer: does every logged spatial entity reach the 3D
view's target frame? (The viewer reports "No transform path from ... to the view's target frame" otherwise,
and leaves the entity out of the scene.)

Rerun's rules (0.41, "Transforms & Coordinate Frames"): every entity lives in a frame, the one its
``CoordinateFrame`` names or else its implicit frame ``tf#<entity path>``; an implicit frame hangs from its
parent entity's implicit frame (up to ``tf#/``) unless a ``Transform3D`` with ``child_frame``/``parent_frame``
names it as a child; a ``Transform3D`` with both fields joins its child frame to its parent frame.
"""

from __future__ import annotations

from pathlib import Path

from app.recording.arm import WORLD_FRAME

SPATIAL = frozenset({"Boxes3D", "Capsules3D", "Cylinders3D", "Ellipsoids3D", "LineStrips3D", "Points3D", "Arrows3D",
                     "Mesh3D", "Asset3D", "Pinhole", "EncodedImage", "Image", "InstancePoses3D"})


def implicit(path: str) -> str:
    """The implicit frame of an entity: ``tf#/world/pin``."""
    return f"tf#{path}"


def _column(batch: object, name: str) -> list[str]:
    return [v[0] for v in batch.column(name).to_pylist() if v] if name in batch.schema.names else []


class TransformGraph:
    """Frames and their parents as a recording logs them (static and over time, all at once)."""

    def __init__(self) -> None:
        self.parent: dict[str, str] = {}  # named child frame -> parent frame
        self.frame_of: dict[str, str] = {}  # entity -> the frame its CoordinateFrame names
        self.spatial: set[str] = set()  # entities with something to draw in 3D (or a camera)

    @classmethod
    def from_rrd(cls, path: Path) -> TransformGraph:
        """The graph of the recording store of the .rrd at ``path``."""
        from rerun.chunk import RrdReader

        graph = cls()
        for chunk in RrdReader(path).stream():
            batch = chunk.to_record_batch()
            names = batch.schema.names
            entity = chunk.entity_path
            children, parents = _column(batch, "Transform3D:child_frame"), _column(batch, "Transform3D:parent_frame")
            graph.parent.update(zip(children, parents, strict=False))
            for frame in _column(batch, "CoordinateFrame:frame"):
                graph.frame_of[entity] = frame
            if any(n.split(":")[0] in SPATIAL for n in names):
                graph.spatial.add(entity)
        return graph

    def up(self, frame: str) -> str | None:
        """The parent of ``frame`` (None at a root)."""
        if frame in self.parent:
            return self.parent[frame]
        if frame.startswith("tf#/") and frame != WORLD_FRAME:
            return implicit(frame[3:].rsplit("/", 1)[0] or "/")
        return None

    def root(self, frame: str) -> str:
        """The root of the tree ``frame`` belongs to (a frame on a cycle counts as its own root)."""
        seen = {frame}
        while (nxt := self.up(frame)) is not None and nxt not in seen:
            seen.add(nxt)
            frame = nxt
        return frame

    def unreachable(self, target: str = WORLD_FRAME) -> dict[str, str]:
        """Spatial entities whose frame has no path to ``target``: entity -> the root its frame reaches."""
        goal = self.root(target)
        out = {}
        for entity in sorted(self.spatial):
            root = self.root(self.frame_of.get(entity, implicit(entity)))
            if root != goal:
                out[entity] = root
        return out

"""The console's aid panel: the predictive display's ghost arm drawn over the camera views, one status line of
the aids, and the aid keys (``V`` toggles the guidance fixture, with any driver).

The ghost (``--aids predict``) is drawn as the wire edges of its boxes, projected with each camera's current view
(:meth:`~app.operator.cameras.rig.CameraView.project`), over the (delayed) image of the real arm. The aid keys
are read from pygame's key state, not its event queue, so they work beside a driver that reads the queue itself
(the keyboard driver); a key toggles on its press.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from app.operator.cameras.rig import CameraView
from app.robot.geometry import CORNERS, half_extents
from app.session.context import TickContext
from app.session.predict import PredictiveDisplay

AID_KEYS: dict[str, str] = {"v": "fixture"}  # console key -> twist aid it toggles
GHOST_RGB = (90, 210, 255)
EDGES = [(i, j) for i in range(8) for j in range(i + 1, 8) if bin(i ^ j).count("1") == 1]  # a box's 12 edges


class AidPanel:
    """Ghost overlay, aid status and aid keys for the console (module docstring).

    Args:
        ghost: the session's predictive display (None: no ghost is drawn).
    """

    def __init__(self, ghost: PredictiveDisplay | None = None) -> None:
        self.ghost = ghost
        self.toggle: Callable[[str], None] = lambda name: None
        self.held: frozenset[str] = frozenset()
        self.toggles = 0

    def start(self, toggle: Callable[[str], None]) -> None:
        """Bind the session's aid switch (``ConsoleAccess.toggle_aid``)."""
        self.toggle = toggle

    def keys(self, held: frozenset[str]) -> None:
        """The aid keys held now: each newly pressed one toggles its aid."""
        for key in sorted((held & frozenset(AID_KEYS)) - self.held):
            self.toggle(AID_KEYS[key])
            self.toggles += 1
        self.held = held & frozenset(AID_KEYS)

    @staticmethod
    def held_keys(pg: object) -> frozenset[str]:
        """The aid keys pygame reports held (its key state, updated by whoever pumps the events)."""
        state = pg.key.get_pressed()
        return frozenset(k for k in AID_KEYS if state[pg.key.key_code(k)])

    def ghost_edges(self, view: CameraView) -> list[tuple[np.ndarray, np.ndarray]]:
        """The ghost's box edges as pixel segments ((u, v), (u, v)) of ``view`` (edges behind it left out)."""
        ghost = self.ghost
        if ghost is None:
            return []
        out = []
        for shape, placement in zip(ghost.geometry.shapes, ghost.placements, strict=True):
            corners = placement.translation + (CORNERS * np.asarray(half_extents(shape))) @ placement.rotation.T
            pixels = [view.project(c) for c in corners]
            out += [(pixels[i], pixels[j]) for i, j in EDGES if pixels[i] is not None and pixels[j] is not None]
        return out

    def draw_ghost(self, pg: object, screen: object, rect: object, view: CameraView | None) -> None:
        """Draw the ghost over the camera tile ``rect`` showing ``view`` (scaled from its image size)."""
        if view is None:
            return
        sx, sy = rect.width / view.width, rect.height / view.height
        for a, b in self.ghost_edges(view):
            pg.draw.line(screen, GHOST_RGB, (rect.x + a[0] * sx, rect.y + a[1] * sy),
                         (rect.x + b[0] * sx, rect.y + b[1] * sy), 1)

    def status(self, tick: TickContext) -> tuple[str, str]:
        """Two short lines: the twist aids switched on and the one acting (how hard); the ghost's lead ("" none)."""
        aids = tick.aids
        on = "+".join(aids.severities) or "none"
        line = f"aids: {on}" + (f"   {aids.aid} {aids.severity:.2f}" if aids.aid else "")
        ghost = self.ghost
        if ghost is None:
            return line, ""
        lead = float(np.linalg.norm(ghost.tool.position - tick.kinematics.pose.position))
        return line, f"ghost {1e3 * ghost.horizon_s:.0f} ms ahead, {1e3 * lead:.0f} mm from the arm"

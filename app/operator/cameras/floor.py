"""The floor for TinyRenderer frames, drawn analytically: a checkered plane z = 0 composited by depth.

TinyRenderer's cost grows with the pixels a triangle covers, and the floor covers most of every image
(~20 of ~25 ms per 320x240 frame). The floor is a flat, unshadowed plane with the two-colour 1 m checker
of PyBullet's ``plane.urdf``, so each pixel's floor colour is known from where its ray meets z = 0. The
mirror renders everything but the floor; this module adds the floor wherever it is nearer than what was
rendered. The two colours are measured once from PyBullet's own rendering of ``plane.urdf`` (same
lighting), so the result matches the full render except along square edges.
"""

from __future__ import annotations

import numpy as np
import pybullet
from pybullet_utils.bullet_client import BulletClient

from app.operator.cameras.rig import CameraView, look_rotation

PROBE_XY = ((-40.5, -40.5), (-39.5, -40.5))  # [m] centres of a white and a blue square, far from any body


class CheckerFloor:
    """Composites the checkered floor into TinyRenderer frames (see module docstring)."""

    def __init__(self) -> None:
        self.colours = np.zeros((2, 3), dtype=np.uint8)  # square colour by parity of floor(x) + floor(y)
        self._rays: dict[tuple[int, int, float], np.ndarray] = {}

    def calibrate(self, client: BulletClient) -> None:
        """Measure the two square colours from PyBullet's rendering of ``plane.urdf`` (loaded, then removed)."""
        floor = client.loadURDF("plane.urdf")
        down = look_rotation(np.array([0.0, 0.0, -1.0]), np.array([0.0, 1.0, 0.0]))
        for x, y in PROBE_XY:
            view = CameraView("probe", np.array([x, y, 2.0]), down, 5.0, 16, 16)
            _, _, rgba, _, _ = client.getCameraImage(16, 16, view.view_matrix(), view.projection_matrix(),
                                                     renderer=pybullet.ER_TINY_RENDERER, shadow=0,
                                                     flags=pybullet.ER_NO_SEGMENTATION_MASK)
            parity = (int(np.floor(x)) + int(np.floor(y))) & 1
            self.colours[parity] = np.asarray(rgba, np.uint8).reshape(16, 16, 4)[8, 8, :3]
        client.removeBody(floor)

    def _camera_rays(self, view: CameraView) -> np.ndarray:
        """Per-pixel ray directions in camera axes with z = -1, shape (H, W, 3) (cached per intrinsics)."""
        key = (view.width, view.height, view.fov_y_deg)
        if key not in self._rays:
            f = view.focal_px
            u = (np.arange(view.width) + 0.5 - view.width / 2) / f
            v = -(np.arange(view.height) + 0.5 - view.height / 2) / f
            rays = np.empty((view.height, view.width, 3))
            rays[..., 0], rays[..., 1], rays[..., 2] = u[None, :], v[:, None], -1.0
            self._rays[key] = rays
        return self._rays[key]

    def composite(self, view: CameraView, rgb: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """``rgb`` (H, W, 3) uint8 with the floor drawn where it is nearer than the z-buffer ``depth`` (H, W)."""
        d = self._camera_rays(view) @ view.rotation.T  # (H, W, 3) world directions, unit camera-axis depth
        with np.errstate(divide="ignore", invalid="ignore"):
            t = -view.eye[2] / d[..., 2]  # [m] camera-axis depth of the floor along each ray
        n, far = view.near_m, view.far_m
        scene = far * n / (far - (far - n) * depth)  # [m] camera-axis depth of what was rendered
        show = (d[..., 2] < 0) & (t > n) & (t < np.minimum(scene, far))
        x = view.eye[0] + t[show] * d[..., 0][show]
        y = view.eye[1] + t[show] * d[..., 1][show]
        out = rgb.copy()
        out[show] = self.colours[(np.floor(x).astype(np.int64) + np.floor(y).astype(np.int64)) & 1]
        return out

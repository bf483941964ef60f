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

    def composite(self, view: CameraView, rgb: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """``rgb`` (H, W, 3) uint8 with the floor drawn where it is nearer than the z-buffer ``depth`` (H, W).

        In float32 and whole-image passes without fancy indexing (~1.8 ms at 320x240, half the float64 version's
        time: the cost is memory traffic); each pixel's world ray is ``u * right + v * up - back``."""
        f, rot = view.focal_px, view.rotation.astype(np.float32)
        u = (np.arange(view.width, dtype=np.float32) + np.float32(0.5 - view.width / 2)) / np.float32(f)
        v = ((np.arange(view.height, dtype=np.float32) + np.float32(0.5 - view.height / 2)) / np.float32(-f))[:, None]
        ray = [(rot[i, 0] * u - rot[i, 2])[None, :] + rot[i, 1] * v for i in range(3)]  # world x, y, z (H, W) each
        ex, ey, ez = (np.float32(c) for c in view.eye)
        n, far = np.float32(view.near_m), np.float32(view.far_m)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            t = -ez / ray[2]  # [m] camera-axis depth of the floor along each ray
            floor_depth = (far / (far - n)) * (1 - n / t)  # its z-buffer value
            show = (ray[2] < 0) & (t > n) & (t < far) & (floor_depth < depth)
            odd = ((np.floor(ex + t * ray[0]).astype(np.int32) + np.floor(ey + t * ray[1]).astype(np.int32)) & 1
                   ).astype(bool)
        out = np.empty_like(rgb)
        for k in range(3):
            floor = np.where(odd, self.colours[1, k], self.colours[0, k])
            np.copyto(out[..., k], np.where(show, floor, rgb[..., k]))
        return out

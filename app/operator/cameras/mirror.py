"""A render-only copy of the simulated scene in another PyBullet client (this process or a render process).

The session's client is scanned once for every body's visual shapes (geometry, size, colour, local
frame); the mirror creates one static visual-only body per shape. Each frame the loop sends only the
link poses (``snapshot``), the mirror places its shapes and renders. A fresh mirror client can load the
EGL plugin before any body exists (which the session's client cannot). Textures are not copied; the
shapes' colours are. The floor is ``plane.urdf``'s checker: re-loaded for EGL, drawn analytically for
TinyRenderer (:mod:`app.operator.cameras.floor`).
"""

from __future__ import annotations

import os
import pkgutil
import sys
import tempfile
from dataclasses import dataclass

import numpy as np
import pybullet
import pybullet_data
from pybullet_utils.bullet_client import BulletClient

from app.core.errors import ConfigError
from app.operator.cameras.floor import CheckerFloor
from app.operator.cameras.rig import CameraView
from app.robot.physics import CachedClient

RENDERERS = ("auto", "egl", "tiny")
SOFTWARE_GL = ("llvmpipe", "softpipe", "swrast", "swiftshader")  # GL_RENDERER names of CPU OpenGL
# from this many pixels per image, ``auto`` renders with EGL even on software OpenGL: llvmpipe takes ~30 ms a frame
# whatever its size, TinyRenderer's fill cost grows with the pixels (320x240: 5-13 ms, 640x480: 24-55 ms)
SOFTWARE_EGL_MIN_PIXELS = 640 * 480


@dataclass(frozen=True)
class VisualShape:
    """One visual shape of a body link: PyBullet geometry type, dimensions, mesh file, local frame, colour."""

    body: int
    link: int  # -1: the base
    geometry: int
    dimensions: tuple[float, ...]
    mesh: str
    local: tuple[float, ...]  # position (3) [m] and xyzw quaternion (4) in the link frame
    rgba: tuple[float, ...]


@dataclass(frozen=True)
class SceneDescription:
    """Every visual shape of the scene, the floor body (re-created from ``plane.urdf``) and, per body, the
    inverse of its base inertial frame (PyBullet reports base poses at the centre of mass)."""

    shapes: tuple[VisualShape, ...]
    floor_body: int
    num_bodies: int
    base_offsets: dict[int, tuple[tuple[float, ...], tuple[float, ...]]]


def describe(client: BulletClient, floor_body: int) -> SceneDescription:
    """Scan ``client`` for the visual shapes of every body (the floor is marked, not described)."""
    shapes, offsets = [], {}
    for i in range(client.getNumBodies()):
        body = client.getBodyUniqueId(i)
        if body == floor_body:
            continue
        dyn = client.getDynamicsInfo(body, -1)
        offsets[body] = client.invertTransform(dyn[3], dyn[4])
        for _, link, geom, dims, mesh, pos, orn, rgba in client.getVisualShapeData(body):
            shapes.append(VisualShape(body, link, geom, tuple(dims), mesh.decode(), (*pos, *orn), tuple(rgba)))
    return SceneDescription(tuple(shapes), floor_body, client.getNumBodies(), offsets)


def snapshot(client: BulletClient, scene: SceneDescription) -> np.ndarray:
    """World poses of the link frames that carry ``scene``'s shapes, shape (S, 7): position [m], xyzw."""
    links: dict[int, list[int]] = {}
    for s in scene.shapes:
        ids = links.setdefault(s.body, [])
        if s.link >= 0 and s.link not in ids:
            ids.append(s.link)
    poses: dict[tuple[int, int], tuple[float, ...]] = {}
    for body, ids in links.items():
        pos, orn = client.getBasePositionAndOrientation(body)
        ipos, iorn = scene.base_offsets[body]
        p, q = client.multiplyTransforms(pos, orn, ipos, iorn)
        poses[(body, -1)] = (*p, *q)
        if ids:
            for link, state in zip(ids, client.getLinkStates(body, ids, computeForwardKinematics=1), strict=True):
                poses[(body, link)] = (*state[4], *state[5])
    return np.array([poses[(s.body, s.link)] for s in scene.shapes]).reshape(-1, 7)


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ax, ay, az, aw = a.T
    bx, by, bz, bw = b.T
    return np.stack([aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz], axis=-1)


def _rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    u, w = q[:, :3], q[:, 3:]
    t = 2 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def _load_egl(client: BulletClient) -> tuple[int, str]:
    """Load PyBullet's EGL plugin into ``client``: (plugin id or -1, what it printed, e.g. GL_RENDERER=...)."""
    loader = pkgutil.get_loader("eglRenderer")
    if loader is None:
        return -1, ""
    with tempfile.TemporaryFile() as out:
        sys.stdout.flush()
        saved = os.dup(1)
        os.dup2(out.fileno(), 1)  # the plugin reports its OpenGL vendor and renderer with printf
        try:
            plugin = client.loadPlugin(loader.get_filename(), "_eglRendererPlugin")
        finally:
            os.dup2(saved, 1)
            os.close(saved)
        out.seek(0)
        return plugin, out.read().decode(errors="replace")


class Mirror:
    """Visual-only copy of a :class:`SceneDescription` in its own DIRECT client.

    Args:
        renderer: ``auto``: EGL where the plugin loads on a hardware OpenGL driver; on a software one
            (Mesa llvmpipe, ~20 ms per frame whatever its size) or without EGL, TinyRenderer with the
            analytic floor of :mod:`app.operator.cameras.floor` (~3x faster than TinyRenderer drawing the floor).
            From ``SOFTWARE_EGL_MIN_PIXELS`` per image (``pixels``, the cameras' width x height) ``auto`` takes
            EGL on software OpenGL too. ``egl``: EGL, or fail if it does not load. ``tiny``: TinyRenderer.
    """

    def __init__(self, renderer: str = "auto", pixels: int = 0) -> None:
        if renderer not in RENDERERS:
            raise ConfigError(f"camera renderer {renderer!r}: choose one of {', '.join(RENDERERS)}")
        self.client = CachedClient(pybullet.DIRECT)
        self.client.setAdditionalSearchPath(pybullet_data.getDataPath())
        self.backend, self.note = "tiny", ""
        if renderer != "tiny":
            software = ""
            if renderer == "auto":  # ask a throw-away client which OpenGL EGL gets (unloading the plugin
                probe = CachedClient(pybullet.DIRECT)  # leaves a client unable to render)
                loaded, text = _load_egl(probe)
                probe.disconnect()
                software = next((s for s in SOFTWARE_GL if s in text.lower()), "") if loaded >= 0 else ""
                software = "" if pixels >= SOFTWARE_EGL_MIN_PIXELS else software
            plugin = -1 if software else _load_egl(self.client)[0]
            if plugin >= 0:
                self.backend = "egl"
            elif software:
                self.note = f"EGL runs on software OpenGL ({software}): TinyRenderer is faster"
            elif renderer == "egl":
                raise ConfigError("the PyBullet EGL renderer plugin did not load here; use --camera-renderer tiny")
            else:
                self.note = "the EGL plugin did not load"
        self.floor = CheckerFloor() if self.backend == "tiny" else None
        self._ids: list[int] = []
        self.renders = 0

    def build(self, scene: SceneDescription) -> None:
        """(Re)create every shape of ``scene`` (removes a previous build)."""
        c = self.client
        c.resetSimulation()
        if self.floor is not None:
            self.floor.calibrate(c)
        else:
            c.loadURDF("plane.urdf")
        self._ids = []
        for s in scene.shapes:
            kw = {"rgbaColor": list(s.rgba)}
            if s.geometry == pybullet.GEOM_BOX:
                vis = c.createVisualShape(s.geometry, halfExtents=[d / 2 for d in s.dimensions[:3]], **kw)
            elif s.geometry in (pybullet.GEOM_CYLINDER, pybullet.GEOM_CAPSULE):
                vis = c.createVisualShape(s.geometry, length=s.dimensions[0], radius=s.dimensions[1], **kw)
            elif s.geometry == pybullet.GEOM_SPHERE:
                vis = c.createVisualShape(s.geometry, radius=s.dimensions[0], **kw)
            elif s.geometry == pybullet.GEOM_MESH and s.mesh and os.path.exists(s.mesh):
                vis = c.createVisualShape(s.geometry, fileName=s.mesh, meshScale=list(s.dimensions[:3]), **kw)
            elif s.geometry == pybullet.GEOM_PLANE:
                vis = c.createVisualShape(s.geometry, planeNormal=[0, 0, 1], **kw)
            else:
                raise ConfigError(f"body {s.body} link {s.link}: visual geometry type {s.geometry} "
                                  f"(mesh {s.mesh!r}) cannot be mirrored for the cameras; use a box, sphere, "
                                  "cylinder, capsule or a mesh file")
            self._ids.append(c.createMultiBody(0, -1, vis))
        self.local = np.array([s.local for s in scene.shapes]).reshape(-1, 7)  # (S, 7)

    def place(self, link_poses: np.ndarray) -> None:
        """Put every shape at its link pose (S, 7) composed with its local visual frame."""
        pos = link_poses[:, :3] + _rotate(link_poses[:, 3:], self.local[:, :3])
        orn = _quat_mul(link_poses[:, 3:], self.local[:, 3:])
        reset = self.client.resetBasePositionAndOrientation
        for body, p, q in zip(self._ids, pos.tolist(), orn.tolist(), strict=True):
            reset(body, p, q)

    def render(self, view: CameraView) -> np.ndarray:
        """RGB image (height, width, 3) uint8 of ``view``."""
        self.renders += 1
        renderer = pybullet.ER_BULLET_HARDWARE_OPENGL if self.backend == "egl" else pybullet.ER_TINY_RENDERER
        _, _, rgba, depth, _ = self.client.getCameraImage(view.width, view.height, view.view_matrix(),
                                                          view.projection_matrix(), renderer=renderer, shadow=0,
                                                          flags=pybullet.ER_NO_SEGMENTATION_MASK)
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(view.height, view.width, 4)[:, :, :3]
        if self.floor is None:
            return rgb
        return self.floor.composite(view, rgb, np.asarray(depth, dtype=np.float32).reshape(view.height, view.width))

    def close(self) -> None:
        """Disconnect the mirror's client."""
        if self.client is not None:
            self.client.disconnect()
            self.client = None  # type: ignore[assignment]

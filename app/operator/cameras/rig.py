"""Camera geometry: views (pose + intrinsics), mounts (fixed, on the tool, altitude-azimuth tracking, a stereo
pair on the tracking head) and the named cameras of the seed's configurations (section 4.5.3).

Camera axes follow OpenGL (and PyBullet): the rotation's columns are the camera's right, up and back
directions in world axes; the camera looks along -back. Image pixels: u to the right, v down, origin at
the top-left corner.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from app.core.errors import ConfigError

WORLD_UP = np.array([0.0, 0.0, 1.0])
Placement = tuple[np.ndarray, np.ndarray]  # camera eye (3,) [m] and rotation (3, 3)


def look_rotation(forward: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Camera rotation (3, 3) (columns right, up, back) looking along ``forward`` (3,) with ``up`` (3,) on top."""
    f = forward / np.linalg.norm(forward)
    right = np.cross(f, up)
    if np.linalg.norm(right) < 1e-9:  # looking straight along up: any right vector will do
        right = np.cross(f, np.array([1.0, 0.0, 0.0]) if abs(f[0]) < 0.9 else np.array([0.0, 1.0, 0.0]))
    right /= np.linalg.norm(right)
    return np.column_stack([right, np.cross(right, f), -f])


@dataclass(frozen=True)
class CameraView:
    """One camera's pose and intrinsics for one frame.

    Attributes:
        name: camera name.
        eye: optical centre in the world [m], shape (3,).
        rotation: camera axes in world axes (3, 3), columns right, up, back.
        fov_y_deg: vertical field of view [deg]; width, height: image size [px]; near_m, far_m: clip planes [m].
    """

    name: str
    eye: np.ndarray
    rotation: np.ndarray
    fov_y_deg: float
    width: int
    height: int
    near_m: float = 0.02
    far_m: float = 30.0

    @property
    def focal_px(self) -> float:
        """Focal length [px] (square pixels)."""
        return 0.5 * self.height / np.tan(np.radians(self.fov_y_deg) / 2)

    def view_matrix(self) -> list[float]:
        """World -> camera transform as PyBullet's 16 floats (column-major)."""
        m = np.eye(4)
        m[:3, :3] = self.rotation.T
        m[:3, 3] = -self.rotation.T @ self.eye
        return m.T.reshape(-1).tolist()

    def projection_matrix(self) -> list[float]:
        """OpenGL perspective projection as PyBullet's 16 floats (column-major)."""
        f, n, far = 1.0 / np.tan(np.radians(self.fov_y_deg) / 2), self.near_m, self.far_m
        m = np.zeros((4, 4))
        m[0, 0], m[1, 1] = f * self.height / self.width, f
        m[2, 2], m[2, 3], m[3, 2] = (far + n) / (n - far), 2 * far * n / (n - far), -1.0
        return m.T.reshape(-1).tolist()

    def project(self, point: np.ndarray) -> np.ndarray | None:
        """Pixel (u, v) [px] of a world point (3,), or None when it lies behind the camera."""
        p = self.rotation.T @ (point - self.eye)  # camera axes: x right, y up, z back
        if p[2] >= 0:
            return None
        depth = -p[2]
        return np.array([self.width / 2 + self.focal_px * p[0] / depth, self.height / 2 - self.focal_px * p[1] / depth])


class Mount(ABC):
    """Where a camera is and where it points, updated once per control tick."""

    @abstractmethod
    def update(self, tool_position: np.ndarray, tool_rotation: np.ndarray, dt_s: float) -> Placement:
        """Advance ``dt_s`` [s] given the tool pose ((3,) [m], (3, 3)); returns (eye (3,) [m], rotation (3, 3))."""


class FixedMount(Mount):
    """A camera fixed in the world at ``eye`` [m] looking at ``target`` [m] (both (3,))."""

    def __init__(self, eye: np.ndarray, target: np.ndarray) -> None:
        self.eye, self.rotation = np.asarray(eye, float), look_rotation(np.asarray(target, float) - eye, WORLD_UP)

    def update(self, tool_position: np.ndarray, tool_rotation: np.ndarray, dt_s: float) -> Placement:
        return self.eye, self.rotation


class ToolMount(Mount):
    """A camera on the gripper: ``offset_m`` (3,) in the tool frame, looking along the tool-frame ``forward``
    axis (3,) with the tool-frame ``up`` axis (3,) on top of the image."""

    def __init__(self, offset_m: np.ndarray, forward: np.ndarray, up: np.ndarray) -> None:
        self.offset, self.forward, self.up = (np.asarray(v, float) for v in (offset_m, forward, up))

    def update(self, tool_position: np.ndarray, tool_rotation: np.ndarray, dt_s: float) -> Placement:
        return tool_position + tool_rotation @ self.offset, look_rotation(tool_rotation @ self.forward,
                                                                           tool_rotation @ self.up)


class AltAzMount(Mount):
    """An altitude-azimuth head that keeps the tool in view (the seed's proposed mount).

    Azimuth turns about world z, altitude tilts above the horizon. Each axis is driven toward the
    direction of the tool at ``gain_per_s`` [1/s] times its angle error, limited to ``max_rate_radps``
    [rad/s]; altitude stays within ``altitude_range_rad`` [rad]. The head starts pointed at the tool.
    """

    def __init__(self, eye: np.ndarray, gain_per_s: float = 4.0, max_rate_radps: float = 1.0,
                 altitude_range_rad: tuple[float, float] = (-1.4, 1.0)) -> None:
        if not (gain_per_s > 0 and max_rate_radps > 0 and altitude_range_rad[0] < altitude_range_rad[1]):
            raise ConfigError("alt-az mount: need gain_per_s > 0 [1/s], max_rate_radps > 0 [rad/s] and "
                              f"altitude_range_rad (low, high) with low < high; got {gain_per_s}, {max_rate_radps}, "
                              f"{altitude_range_rad}")
        self.eye, self.gain, self.max_rate = np.asarray(eye, float), gain_per_s, max_rate_radps
        self.alt_range = altitude_range_rad
        self.azimuth: float | None = None  # [rad]
        self.altitude = 0.0  # [rad]
        self.rates = np.zeros(2)  # last azimuth and altitude rates [rad/s]

    def _wanted(self, point: np.ndarray) -> tuple[float, float]:
        d = point - self.eye
        return float(np.arctan2(d[1], d[0])), float(np.clip(np.arctan2(d[2], np.hypot(d[0], d[1])), *self.alt_range))

    def update(self, tool_position: np.ndarray, tool_rotation: np.ndarray, dt_s: float) -> Placement:
        az, alt = self._wanted(tool_position)
        if self.azimuth is None:
            self.azimuth, self.altitude = az, alt
        else:
            err = np.array([(az - self.azimuth + np.pi) % (2 * np.pi) - np.pi, alt - self.altitude])
            self.rates = np.clip(self.gain * err, -self.max_rate, self.max_rate)
            self.azimuth += float(self.rates[0] * dt_s)
            self.altitude = float(np.clip(self.altitude + self.rates[1] * dt_s, *self.alt_range))
        ca, sa, ce, se = np.cos(self.azimuth), np.sin(self.azimuth), np.cos(self.altitude), np.sin(self.altitude)
        return self.eye, look_rotation(np.array([ce * ca, ce * sa, se]), WORLD_UP)


class StereoHeadMount(AltAzMount):
    """One eye of a stereo pair on the altitude-azimuth head (the seed's "stereoscopic sensors on a movable
    altitude-azimuth base"): the head turns about its pivot ``eye`` [m] exactly as :class:`AltAzMount` does, and the
    eye sits ``side * baseline_m / 2`` along the head's right axis, looking parallel to the other eye. Both eyes of
    a pair get the same inputs every tick, so their heads turn together like one rigid head."""

    def __init__(self, eye: np.ndarray, side: float, baseline_m: float = 0.2, **head: float) -> None:
        if side not in (-1.0, 1.0) or not baseline_m > 0:
            raise ConfigError(f"stereo head: side must be -1 (left) or +1 (right) and baseline_m > 0 [m], got "
                              f"{side}, {baseline_m}")
        super().__init__(eye, **head)
        self.offset_m = side * baseline_m / 2

    def update(self, tool_position: np.ndarray, tool_rotation: np.ndarray, dt_s: float) -> Placement:
        pivot, rotation = super().update(tool_position, tool_rotation, dt_s)
        return pivot + self.offset_m * rotation[:, 0], rotation


@dataclass(frozen=True)
class RigGeometry:
    """Where the cameras go, derived from the arm: everything [m], shape (3,) unless noted.

    Attributes:
        base: the first chain joint's position; tool_home: the tool position at home.
        target: the point the head cameras look at (the world's ``camera_target`` if it has one).
        tool_forward, tool_up: tool-frame unit axes pointing out of the gripper and up at home.
    """

    base: np.ndarray
    tool_home: np.ndarray
    target: np.ndarray
    tool_forward: np.ndarray
    tool_up: np.ndarray

    @property
    def forward(self) -> np.ndarray:
        """Horizontal unit vector from the base toward the tool at home (the workspace direction)."""
        d = (self.tool_home - self.base) * np.array([1.0, 1.0, 0.0])
        return d / np.linalg.norm(d) if np.linalg.norm(d) > 1e-6 else np.array([0.0, 1.0, 0.0])

    @property
    def head_eye(self) -> np.ndarray:
        """The head camera: 0.8 m behind the base, 1.0 m to its left, 1.3 m above the tool's home height."""
        right = np.cross(self.forward, WORLD_UP)
        return self.base - 0.8 * self.forward - 1.0 * right + np.array([0, 0, self.tool_home[2] + 1.3 - self.base[2]])


@dataclass(frozen=True)
class CameraSpec:
    """A named camera: its vertical field of view [deg], near clip [m] and how to mount it."""

    name: str
    fov_y_deg: float
    near_m: float
    mount: Callable[[RigGeometry], Mount]


def _stereo_eye(geo: RigGeometry, side: float) -> np.ndarray:
    return geo.head_eye + side * 0.2 * np.cross(geo.forward, WORLD_UP)  # 0.4 m baseline


CAMERAS: dict[str, CameraSpec] = {
    "head": CameraSpec("head", 60.0, 0.05, lambda g: FixedMount(g.head_eye, g.target)),
    "tool": CameraSpec("tool", 75.0, 0.02, lambda g: ToolMount(-0.15 * g.tool_forward + 0.25 * g.tool_up,
                                                               g.tool_forward - 0.45 * g.tool_up, g.tool_up)),
    "left": CameraSpec("left", 55.0, 0.05, lambda g: FixedMount(_stereo_eye(g, -1.0), g.target)),
    "right": CameraSpec("right", 55.0, 0.05, lambda g: FixedMount(_stereo_eye(g, 1.0), g.target)),
    "track": CameraSpec("track", 40.0, 0.05, lambda g: AltAzMount(g.head_eye)),
    "track_left": CameraSpec("track_left", 40.0, 0.05, lambda g: StereoHeadMount(g.head_eye, -1.0)),
    "track_right": CameraSpec("track_right", 40.0, 0.05, lambda g: StereoHeadMount(g.head_eye, 1.0)),
}
PRESETS: dict[str, tuple[str, ...]] = {"head+tool": ("head", "tool"), "stereo": ("left", "right"),
                                       "tracking": ("track", "tool"),
                                       "stereo-tracking": ("track_left", "track_right"), "none": ()}


def parse_cameras(text: str) -> tuple[str, ...]:
    """Camera names for ``--cameras``: a preset name or camera names joined by '+' (e.g. ``head+track``)."""
    if text in PRESETS:
        return PRESETS[text]
    names = tuple(n for n in text.split("+") if n)
    unknown = [n for n in names if n not in CAMERAS]
    if unknown or not names or len(set(names)) != len(names):
        raise ConfigError(f"--cameras {text!r}: choose a preset ({', '.join(PRESETS)}) or cameras joined by '+' "
                          f"from: {', '.join(CAMERAS)} (each at most once)")
    return names

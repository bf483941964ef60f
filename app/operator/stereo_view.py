"""The console's stereo view (``--stereo-view``) of a camera pair: ``--cameras stereo-tracking`` (the pair on the
tracking alt-az head) or ``--cameras stereo`` (the fixed pair).

- ``side-by-side``: the left eye's image in the left half, the right eye's in the right half, both at tile size
  and without labels, as a 3D display or a headset in side-by-side mode expects;
- ``anaglyph``: one red-cyan image (half-colour: red from the left eye's luminance, green and blue from the right
  eye), for red-cyan glasses, in the left slot; the right slot names the mode.

A pair is shown only once both eyes have a frame from the same capture (the renderers deliver them together).
"""

from __future__ import annotations

import cv2
import numpy as np

from app.core.aids_config import STEREO_VIEWS
from app.core.errors import ConfigError

PAIRS: tuple[tuple[str, str], ...] = (("track_left", "track_right"), ("left", "right"))  # (left eye, right eye)
LUMA_BGR = np.array([0.114, 0.587, 0.299])  # ITU-R BT.601 luminance weights of blue, green, red


def anaglyph(left_bgr: np.ndarray, right_bgr: np.ndarray) -> np.ndarray:
    """Half-colour red-cyan anaglyph (H, W, 3) BGR uint8 of two equal-size BGR uint8 images."""
    out = right_bgr.copy()
    out[..., 2] = np.clip(np.rint(left_bgr.astype(float) @ LUMA_BGR), 0, 255).astype(np.uint8)
    return out


def side_by_side(left_bgr: np.ndarray, right_bgr: np.ndarray) -> np.ndarray:
    """The two images (equal heights) next to each other, left eye first: (H, W_left + W_right, 3)."""
    return np.hstack([left_bgr, right_bgr])


class StereoView:
    """Composes a stereo pair for the console (module docstring).

    Args:
        mode: ``side-by-side`` or ``anaglyph``.
    """

    def __init__(self, mode: str = "side-by-side") -> None:
        if mode not in STEREO_VIEWS:
            raise ConfigError(f"--stereo-view must be one of: {', '.join(STEREO_VIEWS)}, got {mode!r}")
        self.mode = mode
        self._cached: tuple[tuple[float, tuple[int, int]], object] | None = None  # ((capture time, tile), surface)

    @staticmethod
    def pair(names: tuple[str, ...]) -> tuple[str, str] | None:
        """The stereo pair among camera ``names`` when its eyes sit in adjacent slots, left first; else None."""
        for left, right in PAIRS:
            if left in names and right in names and names.index(right) == names.index(left) + 1:
                return left, right
        return None

    def compose(self, left_bgr: np.ndarray, right_bgr: np.ndarray, tile: tuple[int, int]) -> np.ndarray:
        """The view (BGR uint8) of one frame pair, each eye resized to ``tile`` (width, height) [px]."""
        left, right = (cv2.resize(img, tile) if img.shape[1::-1] != tile else img for img in (left_bgr, right_bgr))
        return anaglyph(left, right) if self.mode == "anaglyph" else side_by_side(left, right)

    def draw(self, pg: object, screen: object, names: tuple[str, ...], latest: dict[str, tuple[bytes, float]],
             tile: tuple[int, int], x0: int = 0) -> tuple[str, ...]:
        """Draw the pair's view into its slots of ``screen`` (slot i at x = x0 + i * tile width, tile (w, h)
        [px]); returns the camera names it drew (none until both eyes have the same capture)."""
        pair = self.pair(names)
        if pair is None or pair[0] not in latest or pair[1] not in latest:
            return ()
        (left_jpeg, t_left), (right_jpeg, t_right) = latest[pair[0]], latest[pair[1]]
        if t_left != t_right:
            return ()
        if self._cached is None or self._cached[0] != (t_left, tile):
            left, right = (cv2.imdecode(np.frombuffer(j, np.uint8), cv2.IMREAD_COLOR) for j in (left_jpeg, right_jpeg))
            view = self.compose(left, right, tile)
            self._cached = ((t_left, tile), pg.image.frombuffer(view.tobytes(), (view.shape[1], view.shape[0]), "BGR"))
        x = x0 + names.index(pair[0]) * tile[0]
        screen.blit(self._cached[1], (x, 0))
        if self.mode == "anaglyph":
            pg.draw.rect(screen, (0, 0, 0), (x + tile[0], 0, *tile))
        return pair

"""Render backends: a :class:`~app.operator.cameras.mirror.Mirror` in the loop's process (``loop``) or in a separate
render process fed with link poses over a pipe (``process``). Both return JPEG images (what the operator sees)
and, when a request asks for them, the raw RGB frames (what the H.264 recording encodes).

The render process keeps a camera frame (two 320x240 views, ~40 ms of CPU) off the control loop's core,
so an interactive session keeps real time; it ignores SIGINT (the session ends it) and exits when the
pipe closes (also when the session was killed).
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
import traceback
from abc import ABC, abstractmethod
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from app.core.errors import ConfigError, HmmError
from app.operator.cameras.mirror import Mirror, SceneDescription
from app.operator.cameras.rig import CameraView
from app.operator.cameras.wire import Wire

START_TIMEOUT_S = 60.0  # [s] for the render process to import and build its client
REPLY_TIMEOUT_S = 30.0  # [s] for one frame
INTERACTIVE_NICENESS = 10  # render processes of interactive sessions yield the CPU to the control loop


class RenderError(HmmError):
    """The render process failed or stopped answering; the message carries its traceback."""


@dataclass(frozen=True)
class RenderRequest:
    """One camera frame: link poses (S, 7) [m, xyzw] of the scene at ``time_s`` [s] and the views to render;
    ``raw``: also return the RGB frames (for the video recording)."""

    frame: int
    time_s: float
    poses: np.ndarray
    views: tuple[CameraView, ...]
    raw: bool = False


@dataclass(frozen=True)
class RenderedFrame:
    """JPEG images by camera name for one request, the CPU time [s] the rendering took and, when the request
    asked for them, the RGB frames (H, W, 3) uint8 by camera name."""

    frame: int
    time_s: float
    images: dict[str, bytes]
    render_s: float
    rgb: dict[str, np.ndarray] = field(default_factory=dict)


def encode_jpeg(rgb: np.ndarray, quality: int) -> bytes:
    """JPEG bytes of an RGB image (H, W, 3) uint8."""
    ok, buf = cv2.imencode(".jpg", np.ascontiguousarray(rgb[:, :, ::-1]), [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise RenderError(f"OpenCV could not encode a {rgb.shape} image as JPEG")
    return buf.tobytes()


def render_request(mirror: Mirror, req: RenderRequest, quality: int) -> RenderedFrame:
    """Place the mirror at the request's poses and render + encode every view."""
    t0 = time.process_time()
    mirror.place(req.poses)
    rgb = {v.name: mirror.render(v) for v in req.views}
    images = {name: encode_jpeg(frame, quality) for name, frame in rgb.items()}
    return RenderedFrame(req.frame, req.time_s, images, time.process_time() - t0, rgb if req.raw else {})


class Renderer(ABC):
    """A render backend: ``start`` once, ``submit`` requests, collect frames in submission order."""

    backend = ""  # "egl" or "tiny" once started

    def launch(self) -> None:  # noqa: B027 - optional: only a render process has something to launch early
        """Begin starting up (so several renderers start in parallel); ``start`` finishes."""

    @abstractmethod
    def start(self, scene: SceneDescription) -> None:
        """Build the mirror of ``scene``."""

    @abstractmethod
    def rebuild(self, scene: SceneDescription) -> None:
        """Re-create the mirror after bodies were added to the scene."""

    @abstractmethod
    def submit(self, req: RenderRequest) -> None:
        """Queue one frame."""

    @abstractmethod
    def poll(self) -> list[RenderedFrame]:
        """Frames finished so far (non-blocking)."""

    @abstractmethod
    def wait(self) -> RenderedFrame:
        """Block until the oldest queued frame is finished and return it."""

    @property
    @abstractmethod
    def in_flight(self) -> int:
        """Requests submitted but not yet returned by poll/wait."""

    @abstractmethod
    def close(self) -> None:
        """Release the mirror (and stop the render process)."""


class LoopRenderer(Renderer):
    """Renders synchronously in the loop's process (deterministic, no pipe; costs the loop the render time)."""

    def __init__(self, renderer: str = "auto", quality: int = 60, pixels: int = 0) -> None:
        self.renderer, self.quality, self.pixels = renderer, quality, pixels
        self._done: deque[RenderedFrame] = deque()

    def start(self, scene: SceneDescription) -> None:
        self.mirror = Mirror(self.renderer, self.pixels)
        self.backend = self.mirror.backend
        self.mirror.build(scene)

    def rebuild(self, scene: SceneDescription) -> None:
        self.mirror.build(scene)

    def submit(self, req: RenderRequest) -> None:
        self._done.append(render_request(self.mirror, req, self.quality))

    def poll(self) -> list[RenderedFrame]:
        out = list(self._done)
        self._done.clear()
        return out

    def wait(self) -> RenderedFrame:
        if not self._done:
            raise RenderError("wait() with nothing queued")
        return self._done.popleft()

    @property
    def in_flight(self) -> int:
        return len(self._done)

    def close(self) -> None:
        if getattr(self, "mirror", None) is not None:
            self.mirror.close()
            self.mirror = None


def _yield_to_the_loop(niceness: int) -> None:
    """Lower this process's CPU priority: Linux SCHED_IDLE (a render process waking up never preempts the
    control loop, which nice alone does not prevent: a woken renderer took ~5 ms from the loop's tick);
    elsewhere ``nice``."""
    if hasattr(os, "sched_setscheduler") and hasattr(os, "SCHED_IDLE"):
        os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
    else:
        os.nice(niceness)


def worker_main(fd: int, renderer: str, quality: int, niceness: int = 0, pixels: int = 0) -> None:
    """Render process main (``python -m app.operator.cameras.worker FD RENDERER QUALITY NICENESS PIXELS``): build the
    mirror (``pixels``: the image size for ``auto``'s choice),
    answer requests on the connection ``fd`` until "stop" or the session's end of the pipe closes."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the whole process group; the session stops us
    if niceness:  # interactive: the control loop wins the CPU; frames may come late, ticks may not
        _yield_to_the_loop(niceness)
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)  # the EGL plugin and PyBullet print banners on stdout; the pipe is our only output
    os.environ.setdefault("LP_NUM_THREADS", "1")  # Mesa llvmpipe: one render thread, leave a core to the loop
    conn = Wire(socket.socket(fileno=fd))
    try:
        stderr = os.dup(2)
        os.dup2(devnull, 2)  # the EGL plugin's device banner, while the client starts
        try:
            mirror = Mirror(renderer, pixels)
        finally:
            os.dup2(stderr, 2)
        conn.send(("ready", mirror.backend))
        while True:
            try:
                kind, payload = conn.wait(None)
            except EOFError:
                break
            if kind == "stop":
                break
            if kind == "scene":
                mirror.build(payload)
            else:
                conn.send(("frame", render_request(mirror, payload, quality)))
        mirror.close()
    except Exception:  # reported to the session, which raises RenderError with this traceback
        conn.send(("error", traceback.format_exc()))


class ProcessRenderer(Renderer):
    """Renders in a separate Python process (``python -m app.operator.cameras.worker``) over a socket pair
    (:class:`~app.operator.cameras.wire.Wire`: a frame is taken only once it has arrived whole).

    A plain subprocess, not multiprocessing: nothing of the loop's process (PyBullet, Rerun, the caller's
    main module) is forked or re-imported.
    """

    def __init__(self, renderer: str = "auto", quality: int = 60, niceness: int = 0, pixels: int = 0) -> None:
        self.renderer, self.quality, self.niceness, self.pixels = renderer, quality, niceness, pixels
        self._pending = 0
        self._proc: subprocess.Popen | None = None

    def launch(self) -> None:
        if self._proc is not None:
            return
        ours, theirs = socket.socketpair()
        root = Path(__file__).resolve().parents[3]
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(root), os.environ.get("PYTHONPATH")]))}
        argv = [sys.executable, "-m", "app.operator.cameras.worker", str(theirs.fileno()), self.renderer,
                str(self.quality), str(self.niceness), str(self.pixels)]
        self._proc = subprocess.Popen(argv, pass_fds=[theirs.fileno()], env=env, stdin=subprocess.DEVNULL, cwd=root)
        theirs.close()
        self._conn = Wire(ours)

    def start(self, scene: SceneDescription) -> None:
        self.launch()
        kind, payload = self._recv(START_TIMEOUT_S)
        if kind != "ready":
            raise RenderError(f"render process did not start: {payload}")
        self.backend = str(payload)
        self._conn.send(("scene", scene))

    def rebuild(self, scene: SceneDescription) -> None:
        self._conn.send(("scene", scene))

    def _recv(self, timeout_s: float) -> tuple[str, object]:
        try:
            kind, payload = self._conn.wait(timeout_s)  # type: ignore[misc]
        except TimeoutError:
            raise RenderError(f"render process gave no answer within {timeout_s:g} s") from None
        except EOFError:
            code = self._proc.wait(5.0) if self._proc is not None else None
            raise RenderError(f"render process exited (code {code}); see its error output above") from None
        return self._check(kind, payload)

    @staticmethod
    def _check(kind: str, payload: object) -> tuple[str, object]:
        if kind == "error":
            raise RenderError(f"render process failed:\n{payload}")
        return kind, payload

    def submit(self, req: RenderRequest) -> None:
        self._conn.send(("render", req))
        self._pending += 1

    def poll(self) -> list[RenderedFrame]:
        out: list[RenderedFrame] = []
        if not self._pending:  # nothing asked for: no system call
            return out
        for kind, payload in self._conn.take():  # type: ignore[misc]
            self._check(kind, payload)
            self._pending -= 1
            out.append(payload)  # type: ignore[arg-type]
        return out

    def wait(self) -> RenderedFrame:
        if not self._pending:
            raise RenderError("wait() with nothing queued")
        _, frame = self._recv(REPLY_TIMEOUT_S)
        self._pending -= 1
        return frame  # type: ignore[return-value]

    @property
    def in_flight(self) -> int:
        return self._pending

    def close(self) -> None:
        proc, self._proc = self._proc, None
        if proc is None:
            return
        if proc.poll() is None:
            with contextlib.suppress(BrokenPipeError, OSError):  # it exited meanwhile; wait below reaps it
                self._conn.send(("stop", None))
            try:
                proc.wait(5.0)
            except subprocess.TimeoutExpired:
                proc.terminate()
                proc.wait(5.0)
        self._conn.close()


RENDER_IN: dict[str, type[Renderer]] = {"process": ProcessRenderer, "loop": LoopRenderer}


def make_renderer(where: str, renderer: str, quality: int, interactive: bool = False, pixels: int = 0) -> Renderer:
    """A backend by name (``RENDER_IN``); ``renderer`` is auto/egl/tiny, ``quality`` the JPEG quality 1..100,
    ``pixels`` the cameras' width x height (``auto`` takes EGL for large images, :class:`Mirror`).
    For an interactive session a render process runs at idle priority (SCHED_IDLE) below the loop; headless,
    the loop waits for its frames, so it runs at the loop's priority."""
    if where not in RENDER_IN:
        raise ConfigError(f"--render-in {where!r}: choose one of {', '.join(RENDER_IN)}")
    if not 1 <= quality <= 100:
        raise ConfigError(f"JPEG quality must lie in 1..100, got {quality}")
    if where == "process":
        return ProcessRenderer(renderer, quality, INTERACTIVE_NICENESS if interactive else 0, pixels)
    return RENDER_IN[where](renderer, quality, pixels=pixels)


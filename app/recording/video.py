"""Camera frames recorded as video: one encoder per camera, each packet a Rerun ``VideoStream`` sample.

:class:`VideoStreamLog` encodes RGB frames with PyAV (yuv420p; ``VIDEO_CODECS``: AV1 with SVT-AV1, the default,
which the native viewer decodes by itself, or H.264 with libx264, which it decodes only with the ffmpeg executable
on PATH) and logs every packet as one sample on the camera's image entity (``/cameras/<name>/image``) at the
frame's capture time on ``sim_time``; the codec is logged once, statically. The encoders run with no B-frames and
no lookahead, so each frame comes out as one presentable packet at once: a killed session keeps every frame that
was logged. A keyframe every ``keyframe_s`` (2 s) of capture time, whatever frames were dropped, keeps seeking
quick. :class:`VideoStreams` runs a recording's encoders on one background thread; ``close`` drains them.

Two 320x240 cameras at 10 Hz of pin_place take ~2 MB per minute (JPEG at quality 60: ~11 MB); an encode takes
~1.2 ms per frame on an idle core (``encode_s``), the loop's own share (handing the frame over) ~0.1-0.5 ms.
"""

from __future__ import annotations

import contextlib
import os
import queue
import threading
import time
from dataclasses import dataclass
from fractions import Fraction

import av
import cv2
import numpy as np
import rerun as rr

from app.core.errors import ConfigError

TIME_BASE = Fraction(1, 1_000_000)  # packet timestamps [us]
ENCODER_NICENESS = 5  # the encoder thread yields a shared core to the control loop (it still runs: a full queue blocks)
os.environ.setdefault("SVT_LOG", "1")  # SVT-AV1: errors only (it prints a banner per encoder otherwise)


@dataclass(frozen=True)
class VideoCodecSpec:
    """An encoder for Rerun's ``VideoStream``: PyAV encoder names tried in order, the Rerun codec, encoder options.
    Each must emit one packet per frame at once (no B-frames or lookahead) and honour forced keyframes."""

    encoders: tuple[str, ...]
    rerun_codec: rr.VideoCodec
    options: dict[str, str]
    viewer_note: str


# h264: no lookahead or B-frames (zerolatency), keyframes only where forced (every keyframe_s), IDR so each one
# starts a decodable stream with its SPS/PPS. av1: SVT-AV1's low-delay structure on one thread.
VIDEO_CODECS: dict[str, VideoCodecSpec] = {
    "h264": VideoCodecSpec(("libx264", "h264"), rr.VideoCodec.H264,
                           {"preset": "veryfast", "tune": "zerolatency", "crf": "26", "forced-idr": "1",
                            "x264-params": "scenecut=0"},
                           "the native Rerun viewer decodes H.264 with the ffmpeg executable on PATH"),
    "av1": VideoCodecSpec(("libsvtav1",), rr.VideoCodec.AV1,
                          {"preset": "10", "crf": "35", "svtav1-params": "pred-struct=1:lp=1"},
                          "the native Rerun viewer decodes AV1 by itself (not on Linux arm64)"),
}


def _open_encoder(codec: str, width: int, height: int, rate_hz: float, keyframe_s: float) -> av.VideoCodecContext:
    if codec not in VIDEO_CODECS:
        raise ConfigError(f"video codec {codec!r}: choose one of {', '.join(VIDEO_CODECS)}")
    spec = VIDEO_CODECS[codec]
    for name in spec.encoders:
        try:
            ctx = av.CodecContext.create(name, "w")
        except (av.FFmpegError, ValueError):
            continue
        ctx.width, ctx.height, ctx.pix_fmt = width, height, "yuv420p"
        ctx.time_base, ctx.framerate = TIME_BASE, Fraction(rate_hz).limit_denominator(1000)
        ctx.gop_size = max(1, round(2 * keyframe_s * rate_hz))  # a backstop: keyframes are forced by capture time
        ctx.max_b_frames = 0
        ctx.thread_count = 1  # the loop and the render processes share the cores
        if name == spec.encoders[0]:
            ctx.options = dict(spec.options)
        ctx.open()
        return ctx
    raise ConfigError(f"PyAV has none of the {codec} encoders {', '.join(spec.encoders)}; record the cameras with "
                      "--camera-codec jpeg")


class VideoStreamLog:
    """One camera's video stream in a recording (see the module docstring).

    Args:
        rec: the recording to log into.
        path: the camera's image entity, e.g. ``/cameras/head/image``.
        width, height: frame size [px]; both must be even (yuv420p halves the chroma planes).
        rate_hz: nominal capture rate [Hz] (the encoder's rate control; frames may come at any times).
        keyframe_s: longest capture time [s] between keyframes.
        codec: a key of ``VIDEO_CODECS`` (h264 or av1).
    """

    def __init__(self, rec: rr.RecordingStream, path: str, width: int, height: int, rate_hz: float = 10.0,
                 keyframe_s: float = 2.0, codec: str = "av1") -> None:
        if width % 2 or height % 2 or width < 16 or height < 16:
            raise ConfigError(f"--camera-size {width}x{height}: video needs an even width and height of at least "
                              "16 px (e.g. 320x240); or record with --camera-codec jpeg")
        if not rate_hz > 0 or not keyframe_s > 0:
            raise ConfigError(f"video stream {path}: need rate_hz > 0 [Hz] and keyframe_s > 0 [s], got {rate_hz}, "
                              f"{keyframe_s}")
        self.rec, self.path, self.width, self.height = rec, path, width, height
        self.keyframe_s = keyframe_s
        self._ctx = _open_encoder(codec, width, height, rate_hz, keyframe_s)
        self._times: dict[int, float] = {}  # pts [us] -> capture time [s] of frames inside the encoder
        self._last_pts = -1
        self._key_s = -np.inf  # [s] capture time of the last forced keyframe
        self.frames = 0  # frames encoded
        self.packets = 0  # samples logged
        self.bytes = 0  # [bytes] of samples logged
        self.encode_s = 0.0  # [s] CPU time of the encoding thread spent converting and encoding
        rec.log(path, rr.VideoStream(codec=VIDEO_CODECS[codec].rerun_codec), static=True)

    def frame(self, time_s: float, rgb: np.ndarray) -> None:
        """Encode one RGB frame (height, width, 3) uint8 captured at ``time_s`` [s] and log its packet."""
        if rgb.shape != (self.height, self.width, 3) or rgb.dtype != np.uint8:
            raise ConfigError(f"video stream {self.path}: expected a ({self.height}, {self.width}, 3) uint8 RGB "
                              f"frame, got {rgb.shape} {rgb.dtype}; a stream keeps one size")
        if self._ctx is None:
            raise ConfigError(f"video stream {self.path} is closed; frames after the session's end are not recorded")
        t0 = time.thread_time()
        yuv = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2YUV_I420)  # BT.601 limited range, as swscale
        frame = av.VideoFrame.from_ndarray(yuv, format="yuv420p")
        pts = max(round(time_s * 1e6), self._last_pts + 1)  # strictly increasing, as the encoder requires
        frame.pts, frame.time_base, self._last_pts = pts, TIME_BASE, pts
        if time_s - self._key_s >= self.keyframe_s - 1e-9:
            frame.pict_type = av.video.frame.PictureType.I
            self._key_s = time_s
        self._times[pts] = time_s
        packets = self._ctx.encode(frame)
        self.encode_s += time.thread_time() - t0
        self.frames += 1
        self._log(packets)

    def _log(self, packets: list[av.Packet]) -> None:
        for packet in packets:
            time_s = self._times.pop(packet.pts, None) if packet.pts is not None else None
            if time_s is None:  # the encoder numbers packets by the frames it was given
                continue
            data = bytes(packet)
            self.rec.set_time("sim_time", duration=time_s)
            self.rec.log(self.path, rr.VideoStream.from_fields(sample=data, is_keyframe=packet.is_keyframe))
            self.packets += 1
            self.bytes += len(data)

    def close(self) -> None:
        """Drain the encoder (log every frame still inside it) and release it (idempotent)."""
        ctx, self._ctx = self._ctx, None
        if ctx is None:
            return
        t0 = time.thread_time()
        packets = ctx.encode(None)
        self.encode_s += time.thread_time() - t0
        self._log(packets)


class VideoStreams:
    """The video streams of one recording by image entity, each opened at its camera's first frame (its size),
    encoded on one background thread so the control loop only hands frames over (x264 and OpenCV's colour
    conversion release the GIL). At most ``queue_frames`` frames wait; beyond that :meth:`frame` blocks until
    the encoder catches up. An encoder error is raised by the next :meth:`frame` or by :meth:`close`."""

    def __init__(self, rec: rr.RecordingStream, rate_hz: float = 10.0, queue_frames: int = 8) -> None:
        self.rec, self.rate_hz = rec, rate_hz
        self.streams: dict[str, VideoStreamLog] = {}
        self._queue: queue.Queue[tuple[str, float, np.ndarray, str] | None] = queue.Queue(maxsize=queue_frames)
        self._error: BaseException | None = None
        self._thread: threading.Thread | None = None

    def frame(self, path: str, time_s: float, rgb: np.ndarray, codec: str = "av1") -> None:
        """Queue one RGB frame (H, W, 3) uint8 for the stream on ``path`` at capture time ``time_s`` [s] (the
        stream's ``codec``, a key of ``VIDEO_CODECS``, is set by its first frame)."""
        self._raise()
        if codec not in VIDEO_CODECS:
            raise ConfigError(f"video codec {codec!r}: choose one of {', '.join(VIDEO_CODECS)}")
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="video-encoder", daemon=True)
            self._thread.start()
        self._queue.put((path, time_s, rgb, codec))

    def _run(self) -> None:
        if hasattr(os, "setpriority") and hasattr(threading, "get_native_id"):  # Linux: this thread alone
            with contextlib.suppress(OSError):
                os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), ENCODER_NICENESS)
        while (item := self._queue.get()) is not None:
            if self._error is not None:
                continue  # keep draining so frame() never blocks on a dead encoder
            path, time_s, rgb, codec = item
            try:
                stream = self.streams.get(path)
                if stream is None:
                    height, width = rgb.shape[:2]
                    stream = self.streams[path] = VideoStreamLog(self.rec, path, width, height, self.rate_hz,
                                                                 codec=codec)
                stream.frame(time_s, rgb)
            except Exception as exc:  # raised in the loop's thread by the next frame() or close()
                self._error = exc

    def _raise(self) -> None:
        if self._error is not None:
            error, self._error = self._error, None
            raise error

    @property
    def frames(self) -> int:
        """Frames encoded so far, all streams."""
        return sum(s.frames for s in self.streams.values())

    @property
    def encode_s(self) -> float:
        """Encoder thread CPU time [s] spent converting and encoding, all streams."""
        return sum(s.encode_s for s in self.streams.values())

    def close(self) -> None:
        """Encode every queued frame, drain and release every encoder (the last frames are logged; idempotent)."""
        thread, self._thread = self._thread, None
        if thread is not None:
            self._queue.put(None)
            thread.join()
        for stream in self.streams.values():
            stream.close()
        self._raise()

"""Recorded camera streams: AV1 (the default) or H.264 ``VideoStream`` samples that decode to every frame at the
camera's size and survive compaction, JPEG images with ``--camera-codec jpeg``, the encoders' keyframes and final
flush, and render-process frames that are handed out only once they have arrived whole."""

from __future__ import annotations

import pickle
import socket
from pathlib import Path

import av
import cv2
import numpy as np
import pytest
import rerun as rr
from rerun.chunk import RrdReader

from app.cli.main import config_from_args
from app.core.config import CameraConfig, SessionConfig
from app.core.errors import ConfigError
from app.operator.cameras.wire import HEADER, Wire
from app.operator.hooks import build_hooks
from app.recording.repair import compact
from app.recording.video import VideoStreamLog
from app.session.loop import Session


def _record(path: Path, codec: str, seconds: float = 1.0) -> dict:
    cams = CameraConfig(cameras="head+tool", render_in="loop", renderer="tiny", size_px=(96, 64), codec=codec)
    cfg = SessionConfig(actuators="ideal", duration_s=seconds, record_path=path, cameras=cams)
    with Session(cfg, hooks=build_hooks(cfg)) as session:
        return session.run()


def _column(path: Path, entity: str, name: str) -> list:
    out = []
    for chunk in RrdReader(path).stream():
        batch = chunk.to_record_batch()
        if chunk.entity_path == entity and name in batch.schema.names:
            out += [v[0] if isinstance(v, list) else v for v in batch.column(name).to_pylist()]
    return out


DECODERS = {"av1": "libdav1d", "h264": "h264"}  # PyAV decoder per recorded codec


def _decode(samples: list, codec: str) -> list[np.ndarray]:
    decoder = av.CodecContext.create(DECODERS[codec], "r")
    frames = [f.to_ndarray(format="rgb24") for s in samples for f in decoder.decode(av.Packet(bytes(s)))]
    return frames + [f.to_ndarray(format="rgb24") for f in decoder.decode(None)]


@pytest.mark.parametrize("codec", ["av1", "h264"])
def test_recorded_cameras_are_video_streams_that_decode_to_every_frame(tmp_path: Path, codec: str) -> None:
    assert CameraConfig().codec == "av1"  # the default: the viewer decodes it without ffmpeg
    rrd = tmp_path / "video.rrd"
    metrics = _record(rrd, codec)
    assert metrics["cameras"]["codec"] == codec and metrics["cameras"]["encode_ms_mean"] > 0
    want = {"av1": rr.VideoCodec.AV1, "h264": rr.VideoCodec.H264}[codec].value
    for name in ("head", "tool"):
        entity = f"/cameras/{name}/image"
        assert _column(rrd, entity, "VideoStream:codec") == [want]  # once, statically
        assert not _column(rrd, entity, "EncodedImage:blob")
        samples = _column(rrd, entity, "VideoStream:sample")
        times = [t.total_seconds() for t in _column(rrd, entity, "sim_time") if t is not None]
        assert len(samples) == 11 and np.allclose(times, np.arange(11) * 0.1)  # every capture, at its time
        frames = _decode(samples, codec)
        assert len(frames) == 11 and all(f.shape == (64, 96, 3) for f in frames)
        assert np.ptp(frames[-1]) > 50  # a picture (floor, arm), not a flat or black frame
    compact(rrd)  # the session's end compacts: the video must stay playable
    assert len(_decode(_column(rrd, "/cameras/head/image", "VideoStream:sample"), codec)) == 11


def test_camera_codec_jpeg_still_records_jpeg_images(tmp_path: Path) -> None:
    cfg = config_from_args(["--headless", "--cameras", "head", "--camera-codec", "jpeg"])
    assert cfg.cameras.codec == "jpeg"
    rrd = tmp_path / "jpeg.rrd"
    _record(rrd, "jpeg")
    blobs = _column(rrd, "/cameras/tool/image", "EncodedImage:blob")
    assert len(blobs) == 11 and not _column(rrd, "/cameras/tool/image", "VideoStream:sample")
    image = cv2.imdecode(np.frombuffer(bytes(blobs[-1]), np.uint8), cv2.IMREAD_COLOR)
    assert image.shape == (64, 96, 3)


def test_an_unknown_codec_lists_the_choices() -> None:
    with pytest.raises(ConfigError, match=r"--camera-codec.*av1, h264, jpeg"):
        CameraConfig(codec="mpeg2")
    from app.operator.cameras import CameraSettings

    with pytest.raises(ConfigError, match=r"even width and height.*--camera-codec jpeg"):
        CameraSettings(("head",), width=161, height=96)


@pytest.mark.parametrize("codec", ["av1", "h264"])
def test_the_encoder_logs_every_frame_by_close_with_a_keyframe_every_two_seconds(tmp_path: Path, codec: str) -> None:
    rec = rr.RecordingStream("video_test")
    rrd = tmp_path / "stream.rrd"
    rec.save(rrd)
    stream = VideoStreamLog(rec, "/cameras/x/image", 64, 48, rate_hz=10.0, codec=codec)
    times = [i * 0.1 for i in range(60) if i % 7 != 3]  # 6 s at 10 Hz with some captures dropped
    for t in times:
        frame = np.full((48, 64, 3), 90, np.uint8)
        frame[10:30, int(t * 8):int(t * 8) + 10] = (220, 40, 40)  # a square moving across a flat scene
        stream.frame(t, frame)
    stream.close()
    rec.flush()
    rec.disconnect()
    assert stream.frames == stream.packets == len(times)
    keys = _column(rrd, "/cameras/x/image", "VideoStream:is_keyframe")
    key_times = [t for t, k in zip(times, keys, strict=True) if k]
    assert np.allclose(key_times, [0.0, 2.0, 4.0])  # capture time, not frame counts (some were dropped)
    samples = _column(rrd, "/cameras/x/image", "VideoStream:sample")
    assert len(_decode(samples[times.index(2.0):], codec)) == len(times) - times.index(2.0)  # seekable
    with pytest.raises(ConfigError, match="closed"):
        stream.frame(7.0, np.zeros((48, 64, 3), np.uint8))


def test_a_message_sent_in_pieces_is_taken_only_once_whole() -> None:
    ours, theirs = socket.socketpair()
    wire = Wire(ours)
    message = ("frame", np.arange(100_000, dtype=np.uint8))
    body = pickle.dumps(message)
    data = HEADER.pack(len(body)) + body
    theirs.sendall(data[:50_000])  # the render process preempted halfway through a frame
    assert wire.take() == []
    theirs.sendall(data[50_000:] + data)  # the rest, then a second message
    got = wire.take()
    assert len(got) == 2 and all(np.array_equal(g[1], message[1]) for g in got)
    theirs.close()
    with pytest.raises(EOFError):
        wire.wait(1.0)
    wire.close()


def test_a_recording_cut_short_keeps_playable_video_after_repair(tmp_path: Path) -> None:
    from app.recording.repair import repair

    rrd = tmp_path / "cut.rrd"
    _record(rrd, "av1", seconds=2.0)
    data = rrd.read_bytes()
    rrd.write_bytes(data[: len(data) * 2 // 3])  # the file a killed session leaves: no footer, a torn last chunk
    repair(rrd)
    samples = _column(rrd, "/cameras/head/image", "VideoStream:sample")
    assert len(samples) >= 5 and len(_decode(samples, "av1")) == len(samples)  # every kept frame decodes

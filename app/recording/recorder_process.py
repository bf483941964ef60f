"""The recorder process's side of :mod:`app.recording.process`: a :class:`~app.recording.recorder.Recorder` fed
the loop's calls, in order, until ``close`` or the end of the connection (the loop's process gone: then everything
received is written and the file finished). Every message is acknowledged with the time of its last tick (the loop
keeps its lead bounded by it); errors and the file writer's health go back as they are found.
"""

from __future__ import annotations

import contextlib
import pickle
import queue
import signal
import threading
import time
from multiprocessing.connection import Connection
from pathlib import Path

import numpy as np

from app.core.errors import ConfigError
from app.recording.recorder import Recorder

BLOCK_S, BLOCK_TICKS = 0.2, 64  # [s], ticks: the recorder process's blocks (a third of the Rerun calls per tick)
WINDOW_S = 0.25  # [s] its crash window: what a SIGKILL of the recorder process itself may lose
CHECK_S = 0.5  # [s] simulated time between the recorder process's own looks at its file writer
QUEUED = 50  # messages (~2 s of ticks) the recorder process holds before the loop waits for it


def _reader(conn: Connection, inbox: queue.Queue) -> None:
    """Read messages into ``inbox`` (None at the end), so the loop never waits while a frame is encoded."""
    try:
        while True:
            inbox.put(conn.recv_bytes())
    except (EOFError, OSError):
        inbox.put(None)


def serve(conn: Connection, path: Path, urdf_path: Path, joint_names: list[str], finger_joints: list[str],
          write_footer: bool) -> None:
    """The recorder process: a Recorder fed the loop's calls until ``close`` or the end of the connection."""
    for sig in (signal.SIGINT, signal.SIGTERM, getattr(signal, "SIGHUP", None)):
        if sig is not None:
            signal.signal(sig, signal.SIG_IGN)  # the loop ends the recording, also after Ctrl-C
    t0 = time.process_time()
    try:
        recorder = Recorder(path, urdf_path, joint_names, finger_joints, flush_every=BLOCK_TICKS,
                            flush_interval_s=BLOCK_S, write_footer=write_footer, crash_window_s=WINDOW_S)
    except Exception as exc:  # the loop raises it
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
        return
    conn.send(("ready", None))
    inbox: queue.Queue = queue.Queue(QUEUED)
    threading.Thread(target=_reader, args=(conn, inbox), name="recorder-reader", daemon=True).start()
    layouts: dict[int, tuple[int, tuple[str, ...], list[int]]] = {}
    ticks, failed, closing, told = 0, False, False, False
    check_s = CHECK_S  # [s] time of the next look at the writer's health
    done_s = -np.inf  # [s] the last tick handed to the Recorder
    while not closing and (data := inbox.get()) is not None:
        for name, args in pickle.loads(data):
            if name == "close":
                closing = True
                break
            if failed and name != "problem":  # taken in, not written: the loop raises the first error
                done_s = args[0][-1] if name == "ticks" else done_s
                continue
            try:
                if name == "ticks":  # per tick the arm's joint values, then every series: one row of a block
                    times, key, layout, block, poses = args
                    if layout is not None:
                        n_joints, paths, widths = layout
                        layouts[key] = (n_joints, paths, np.cumsum((n_joints, *widths)).tolist())
                    n_joints, paths, bounds = layouts[key]
                    for k, (time_s, flat) in enumerate(zip(times, block, strict=True)):
                        if poses is not None and poses[k]:  # the moving bodies' poses written into this row
                            for pose in poses[k]:
                                recorder.body_pose(*pose)
                        row = {p: flat[bounds[i]:bounds[i + 1]] for i, p in enumerate(paths)}
                        recorder.tick(time_s, flat[:n_joints], row)
                        ticks, done_s = ticks + 1, time_s
                        if time_s >= check_s and not told:  # the writer's health, told to the loop at once
                            check_s = time_s + CHECK_S
                            why = recorder.problem(0.0)
                            if why is not None:
                                conn.send(("problem", why))
                                told = True
                elif name == "problem":
                    conn.send(("problem", recorder.problem(args[0])))
                else:
                    getattr(recorder, name)(*args)
            except ConfigError as exc:
                conn.send(("config", str(exc)))
                failed = True
            except Exception as exc:  # a failed write or a broken writer: the loop ends the run with it
                conn.send(("error", f"{type(exc).__name__}: {exc}"))
                failed = True
            if failed and name == "ticks":  # the rest of the block is taken in, not written
                done_s = args[0][-1]
        if not closing:
            conn.send(("done", done_s))
    summary: dict[str, float | str] = {"ticks": ticks}
    try:
        recorder.close()
    except Exception as exc:
        summary["error"] = str(exc)
    summary["cpu_s"] = time.process_time() - t0
    if recorder.videos is not None:  # the camera encoders' CPU time [s] and frames
        summary["video_encode_s"], summary["video_frames"] = recorder.videos.encode_s, recorder.videos.frames
    with contextlib.suppress(OSError):  # the loop's process may be gone: the file is finished all the same
        conn.send(("closed", summary))

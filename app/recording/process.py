"""The recorder in a process of its own: the loop's process only queues its calls and sends them in batches.

:class:`RecorderProcess` has the :class:`~app.recording.recorder.Recorder` methods a session uses. Each call is
kept in order, and every ``SEND_INTERVAL_S`` (0.04 s) of simulated time the queued calls go to the recorder
process in one message, each tick's row flattened into one array and consecutive rows stacked into one block. So
the loop pays ~70 us a tick instead of the Recorder's few hundred (Arrow blocks, Rerun's chunking, video encoding
and the file writer run on the other core).
The recorder process writes the same file a Recorder in the loop would. It ignores Ctrl-C, SIGTERM and SIGHUP and
ends when told to or when the loop's process is gone: then it writes everything it received (a killed loop loses
under 0.05 s) and finishes the file. Errors come back: a call the Recorder refused is raised at a later tick, and
the writer's health is reported by :meth:`problem`. The recorder process's side is
:mod:`app.recording.recorder_process`.

Processes come from a fork server (one per loop process, started at the first recording; the recorder's imports
are preloaded there, so a recording starts in ~0.1 s) where the platform has one, else spawned.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import pickle
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from app.core.errors import ConfigError, OutputError
from app.recording.recorder import record_every
from app.recording.recorder_process import serve
from app.recording.writer import CLOSE_TIMEOUT_S, DEAD_WRITER_WAIT_S

SEND_INTERVAL_S = 0.04  # [s] most simulated time the loop's process keeps ticks before it sends them
MAX_LAG_S = 0.25  # [s] most simulated time the loop may run ahead of what the recorder process has taken in
START_LAG_S = 2.0  # [s] the same until it took the first tick
STUCK_S = 10.0  # [s] wall time without progress after which the recorder process is taken for stuck
CLOSE_WAIT_S = CLOSE_TIMEOUT_S + DEAD_WRITER_WAIT_S + 20.0  # [s] most wall time close() waits for the process
FORWARDED = ("event", "text", "image", "video_frame", "pinhole", "pose", "strip", "static_shapes", "static_text",
             "state_series", "camera_layout", "arm_pose", "live_viewer")


@contextmanager
def _main_module_hidden() -> Iterator[None]:
    """Start a process without the loop's main module: multiprocessing would run the script (or the ``-m``
    module) again in the new process, which needs nothing of it, and a script that opens a recorded Session at
    its top level would start recording again there."""
    main = sys.modules.get("__main__")
    if main is None:
        yield
        return
    saved = {key: main.__dict__[key] for key in ("__file__", "__spec__") if key in main.__dict__}
    main.__dict__.pop("__file__", None)
    main.__spec__ = None
    try:
        yield
    finally:
        main.__dict__.update(saved)


@contextmanager
def _quiet_footer_warning() -> Iterator[None]:
    """Start a process with Rerun's warning about the missing footer index silenced (as ``main.py`` does for the
    command line; a RUST_LOG of the user's own wins): the live file leaves the footer out on purpose and compaction
    writes it. The loop's own environment is left as it was."""
    if "RUST_LOG" in os.environ:
        yield
        return
    os.environ["RUST_LOG"] = "warn,re_log_encoding::rrd::file_sink=error"
    try:
        yield
    finally:
        os.environ.pop("RUST_LOG", None)


def _context() -> mp.context.BaseContext:
    if "forkserver" in mp.get_all_start_methods():
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(["app.recording.process"])
        return ctx
    return mp.get_context("spawn")


class RecorderProcess:
    """A :class:`~app.recording.recorder.Recorder` (its path, URDF, joints and footer choice) in its own process.

    The loop may run ahead of the recorder process by at most ``MAX_LAG_S`` of simulated time: then it waits
    for it (a recording is never behind by more, so a dead writer is noticed soon and a crash of both processes
    loses little); a recorder process that answers nothing for ``STUCK_S`` of wall time is reported by
    :meth:`problem` and sent nothing more."""

    def __init__(self, path: Path, urdf_path: Path, joint_names: list[str], finger_joints: list[str],
                 write_footer: bool = True) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path, self.n_fingers = path, len(finger_joints)
        ctx = _context()
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=serve, args=(child, path, urdf_path, list(joint_names),
                                                     list(finger_joints), write_footer),
                                 name="hmm-recorder", daemon=False)
        with _main_module_hidden(), _quiet_footer_warning():
            self._proc.start()
        child.close()
        self._calls: list[tuple[str, tuple]] = []
        # the run of ticks not queued yet (one layout): times [s], layout id, layout (None: sent before), rows
        self._run_times: list[float] = []
        self._run_key, self._run_layout, self._run_rows = -1, None, []
        self._run_poses: list[list[tuple] | None] = []  # per row of the run: the body poses written into it
        self._next_poses: list[tuple] = []  # body_pose calls for the coming tick (they ride along with its row)
        self._layouts: dict[tuple[int, tuple[str, ...], tuple[int, ...]], int] = {}  # row layout -> its id
        self._first_s: float | None = None  # [s] time of the first tick not sent yet
        self._sent_s = self._done_s = -np.inf  # [s] last tick sent / written by the recorder process
        self._error: tuple[str, str] | None = None  # (kind, message) of the first call the recorder refused
        self._problem: str | None = None  # why the file is not being written
        self.summary: dict[str, float | str] = {}  # what the recorder process reported when it finished
        self._closed = self._deaf = self._heard = False  # _heard: a tick was acknowledged
        self._error_raised = False
        self._started()

    def _started(self) -> None:
        """Wait for the recorder process's Recorder (the arm's meshes logged, the file open); an OutputError
        when it could not be made."""
        try:
            ready = self._conn.poll(STUCK_S) and self._conn.recv()
        except (EOFError, OSError):  # it ended before it could say why (its stderr may)
            ready = None
        if ready and ready[0] == "ready":
            return
        self._conn.close()
        self._proc.join(5.0)
        if self._proc.is_alive():
            self._proc.kill()
        why = ready[1] if ready else f"no answer in {STUCK_S:g} s (exit code {self._proc.exitcode})"
        raise OutputError(f"--record {self.path} could not be started: {why}")

    @property
    def pid(self) -> int | None:
        """The recorder process's id."""
        return self._proc.pid

    def _queue(self, name: str, args: tuple) -> None:
        self._end_run()
        self._calls.append((name, args))

    def _end_run(self) -> None:
        """Queue the ticks since the last call as one ``ticks`` call: their times, layout and rows as one 2-D array
        (pickled at a fraction of the cost of one array per tick)."""
        if self._run_rows:
            poses = self._run_poses if any(self._run_poses) else None
            self._calls.append(("ticks", (self._run_times, self._run_key, self._run_layout, np.stack(self._run_rows),
                                          poses)))
            self._run_times, self._run_rows, self._run_poses = [], [], []
            self._run_layout = None  # sent with this call

    def set_rate(self, record_hz: float, loop_hz: float) -> None:
        """:meth:`Recorder.set_rate` (checked here, so a bad ``--record-hz`` is refused at once)."""
        record_every(record_hz, loop_hz)
        self._queue("set_rate", (record_hz, loop_hz))

    def tick(self, time_s: float, joint_values: np.ndarray, values: dict[str, np.ndarray]) -> None:
        """:meth:`Recorder.tick`: queues this tick's row; every ``SEND_INTERVAL_S`` of simulated time the calls
        since the last send go to the recorder process (one message, one wake-up of it). Raises the first error
        the recorder process reported (a ConfigError for a series it cannot store)."""
        if self._error is not None:
            self._raise_error()
        arrays = list(values.values())
        layout = (len(joint_values), tuple(values), tuple(len(a) for a in arrays))
        key = self._layouts.get(layout)
        new = key is None
        if new:
            key = self._layouts[layout] = len(self._layouts)
        if key != self._run_key or new:
            self._end_run()
            self._run_key, self._run_layout = key, layout if new else None
        self._run_times.append(time_s)
        self._run_rows.append(np.concatenate([joint_values, *arrays]))
        if self._next_poses:
            self._run_poses.append(self._next_poses)
            self._next_poses = []
        else:  # (no new list a tick in a world without moving bodies)
            self._run_poses.append(None)
        if self._first_s is None:
            self._first_s = time_s
            if self._done_s == -np.inf:
                self._done_s = time_s  # the lead is counted from the first tick
        if time_s - self._first_s >= SEND_INTERVAL_S - 1e-9:
            self._sent_s = time_s
            self._send()
            if self._sent_s - self._done_s > MAX_LAG_S / 2:  # by what was heard last: hear the news (errors too)
                self._receive()
                if self._sent_s - self._done_s > self._max_lag_s:
                    self._catch_up()

    def body_pose(self, path: str, time_s: float | None, position: object, quaternion: object) -> None:
        """:meth:`Recorder.body_pose`: a static pose is queued; a pose for the coming tick goes with its row (so a
        world with moving bodies still sends its ticks as one block)."""
        if time_s is None:
            self._queue("body_pose", (path, time_s, position, quaternion))
        else:
            self._next_poses.append((path, time_s, position, quaternion))

    def _raise_error(self) -> None:
        kind, message = self._error
        self._error_raised = True
        raise (ConfigError if kind == "config" else OutputError)(message)

    def _send(self) -> None:
        self._end_run()
        calls, self._calls, self._first_s = self._calls, [], None
        if self._deaf:  # a recorder process that stopped answering or ended is sent nothing more
            return
        try:
            self._conn.send_bytes(pickle.dumps(calls, protocol=pickle.HIGHEST_PROTOCOL))
        except OSError:  # it ended (a broken pipe): reported by problem(), the loop ends the run there
            self._problem = self._problem or self._gone()

    @property
    def _max_lag_s(self) -> float:
        """[s] how far ahead the loop may be: ``START_LAG_S`` until the recorder process took the first tick
        (with it, it sends the first review layout: tens of milliseconds), then ``MAX_LAG_S``."""
        return MAX_LAG_S if self._heard else START_LAG_S

    def _catch_up(self) -> None:
        """Wait until the recorder process is within ``MAX_LAG_S`` (or stuck, or gone)."""
        deadline = time.monotonic() + STUCK_S
        while self._problem is None and self._error is None and self._sent_s - self._done_s > self._max_lag_s:
            if time.monotonic() > deadline:
                self._problem, self._deaf = f"the recorder process wrote nothing for {STUCK_S:g} s", True
            elif self._conn.poll(0.1):
                self._receive()
            elif not self._proc.is_alive():
                self._problem = self._gone()

    def _receive(self) -> None:
        try:
            while self._conn.poll(0):
                kind, payload = self._conn.recv()
                if kind == "done":
                    self._done_s, self._heard = payload, True
                elif kind == "problem":
                    self._problem = self._problem or payload
                elif kind in ("config", "error") and self._error is None:
                    self._error = (kind, payload)
                elif kind == "closed":
                    self.summary = payload
        except (EOFError, OSError):
            self._problem = self._problem or self._gone()

    def _gone(self) -> str:
        self._deaf = True
        self._proc.join(1.0)
        return f"the recorder process ended (exit code {self._proc.exitcode})"

    def problem(self, timeout_s: float) -> str | None:
        """Why the file stopped being written (:meth:`Recorder.problem`, asked of the recorder process: the answer
        arrives by a later call), or None while it is healthy."""
        self._receive()
        if self._problem is None and self._error is not None and self._error[0] == "error":
            self._problem = self._error[1]
        if self._problem is None:
            if self._proc.is_alive():
                self._queue("problem", (timeout_s,))
                self._send()
            else:
                self._problem = self._gone()
        return self._problem

    def close(self) -> None:
        """Send what is queued, let the recorder finish the file (:meth:`Recorder.close`) and end its process.
        Raises OutputError when a recording that seemed healthy could not be finished (with the repair command);
        a problem :meth:`problem` already reported is not raised again."""
        if self._closed:
            return
        self._closed = True
        known = self._problem
        message = finished = None
        try:
            self._end_run()
            self._calls += [("body_pose", args) for args in self._next_poses]  # (no tick came for them)
            self._queue("close", ())
            self._send()
            deadline = time.monotonic() + (5.0 if self._deaf else CLOSE_WAIT_S)
            while not self.summary and time.monotonic() < deadline and self._proc.is_alive():
                if self._conn.poll(0.05):
                    self._receive()
            self._receive()
            if self.summary.get("error"):  # the Recorder's own OutputError (it names the repair)
                finished = str(self.summary["error"])
            elif not self.summary:
                message = self._problem or "it did not finish"
        except OSError:
            message = self._problem or self._gone()
        finally:
            self._conn.close()
            self._proc.join(5.0)
            if self._proc.is_alive():
                self._proc.kill()
                self._proc.join(5.0)
        if self._error is not None:
            if not self._error_raised:
                self._raise_error()
            return  # the first error was raised already: what followed from it is not raised again
        if finished and known is None:
            raise OutputError(finished)
        if message and known is None:
            raise OutputError(f"{self.path} could not be finished ({message}); mend it with: python main.py "
                              f"repair '{self.path}'")


def _forward(name: str):
    def call(self: RecorderProcess, *args: object) -> None:
        self._queue(name, args)

    call.__name__ = name
    call.__doc__ = f":meth:`Recorder.{name}`, queued for the recorder process."
    return call


for _name in FORWARDED:
    setattr(RecorderProcess, _name, _forward(_name))

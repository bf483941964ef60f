"""``python main.py repair FILE [-o OUT]``: make a killed recording whole with Rerun's ``rrd optimize``.

A session killed with SIGKILL leaves an .rrd without its footer (``rerun rrd verify`` rejects it) and
with many small chunks. ``rerun rrd optimize`` reads every complete message, compacts the chunks and
writes a new file with a footer. The Rerun CLI is the one installed next to this Python (the venv's
``bin/rerun``), else ``rerun`` on PATH.

Only Rerun recordings are touched: a file that does not start with Rerun's stream header (``RRF``), or whose
repaired copy holds no data, is refused with an error and left as it was. Without ``-o`` the repaired file
replaces FILE only after the copy was written and read back; with ``-o OUT`` the session's command log
(``FILE.commands.jsonl``) is copied next to OUT so ``--driver replay --replay-from OUT`` still finds it.

A live recording holds several review layouts (the first tick's, then the final one at close) and
``rrd optimize`` reorders their activation at random, so the repaired or compacted file keeps exactly one:
the layout rebuilt from the content the recording stores (``app.recording.content.LAYOUT_PROPERTY``).
Recordings without it (made before it existed) keep their layouts as they are.
"""

from __future__ import annotations

import argparse
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from app.core.errors import ConfigError, HmmError


class RepairError(HmmError):
    """``rerun rrd optimize`` could not read the recording; the message carries its output."""


def rerun_cli() -> str:
    """Path of the Rerun CLI (next to sys.executable in a venv, else on PATH)."""
    beside = Path(sys.executable).with_name("rerun")
    found = str(beside) if beside.exists() else shutil.which("rerun")
    if found is None:
        raise ConfigError("the rerun CLI was not found next to this Python or on PATH; install rerun-sdk")
    return found


WAKE_S = 0.05  # [s] longest wait for a Rerun child before signals are looked at again
MAGIC = b"RRF"  # every Rerun stream (.rrd) starts with "RRF" and a format digit
MIN_BYTES = 16  # the stream header alone; a shorter file holds nothing to recover


def check_recording(path: Path) -> None:
    """Raise :class:`ConfigError` unless ``path`` is a file that starts like a Rerun recording."""
    if path.is_dir():
        raise ConfigError(f"{path} is a directory; pass the .rrd file of the session")
    if not path.is_file():
        raise ConfigError(f"{path} does not exist; pass the .rrd of the killed session")
    with path.open("rb") as fh:
        head = fh.read(MIN_BYTES)
    if len(head) < MIN_BYTES or not head.startswith(MAGIC):
        what = "is empty" if not head else f"is not a Rerun recording (it does not start with {MAGIC.decode()})"
        raise ConfigError(f"{path} {what}; nothing was changed. Pass the .rrd a session wrote")


class SignalGuard:
    """While active (main thread only), SIGINT and SIGTERM never raise mid-cleanup: the first kills the running
    Rerun child, every one is remembered, and :meth:`check` raises KeyboardInterrupt once the caller may stop.
    So a double Ctrl-C during a repair leaves no orphaned ``rerun rrd optimize`` and no partial copy."""

    def __init__(self) -> None:
        self.signals: list[str] = []
        self.child: subprocess.Popen | None = None
        self._previous: dict[int, object] = {}

    def _handler(self, signum: int, frame: object) -> None:
        self.signals.append(signal.Signals(signum).name)
        if self.child is not None and self.child.poll() is None:
            self.child.kill()

    def check(self) -> None:
        """Raise KeyboardInterrupt if a signal arrived."""
        if self.signals:
            raise KeyboardInterrupt(self.signals[0])

    def __enter__(self) -> SignalGuard:
        if threading.current_thread() is threading.main_thread():
            self._previous = {sig: signal.signal(sig, self._handler) for sig in (signal.SIGINT, signal.SIGTERM)}
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, old in self._previous.items():
            signal.signal(sig, old)


def _run(argv: list[str], timeout_s: float, guard: SignalGuard | None = None) -> subprocess.CompletedProcess:
    """Run the Rerun CLI in its own session (a terminal's Ctrl-C reaches only this process, which kills it);
    on a timeout or a signal (``guard``) the child is killed and waited for: no orphan."""
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            stdin=subprocess.DEVNULL, start_new_session=True)
    if guard is not None:
        guard.child = proc
    deadline = time.monotonic() + timeout_s
    try:
        while True:  # short waits: a signal delivered to another thread runs its handler within WAKE_S
            try:
                out, err = proc.communicate(timeout=WAKE_S)
                break
            except subprocess.TimeoutExpired:
                if time.monotonic() > deadline:
                    raise
    except BaseException:
        proc.kill()
        proc.communicate()
        raise
    finally:
        if guard is not None:
            guard.child = None
    if guard is not None:
        guard.check()
    return subprocess.CompletedProcess(argv, proc.returncode, out, err)


MAX_ROWS = 1024  # rows per compacted chunk (Rerun's default: 4096); see optimize


def optimize(src: Path, dst: Path, timeout_s: float = 600.0, guard: SignalGuard | None = None) -> None:
    """``rerun rrd optimize SRC -o DST``, retried with ``--continue-on-error`` for a torn last message.

    Chunks of ``MAX_ROWS`` rows (10 s at 100 Hz): a chunk is compressed as a whole (LZ4, which finds repeats only
    within 64 KB), and in chunks this size a series' list offsets repeat the previous column's within reach, so
    a recording longer than 10 s is smaller (a 35 s hoist_chain session by ~4 % per minute, 0.18 MB) than with
    Rerun's 4096-row chunks."""
    base = [rerun_cli(), "rrd", "optimize", str(src), "-o", str(dst), "--max-rows", str(MAX_ROWS)]
    out = _run(base, timeout_s, guard)
    if out.returncode != 0:
        out = _run([*base, "--continue-on-error"], timeout_s, guard)
    if out.returncode != 0 or not dst.is_file():
        raise RepairError(f"rerun rrd optimize failed on {src} (exit {out.returncode}); {src} is unchanged:\n"
                          f"{out.stderr[-2000:]}")


def count_chunks(path: Path) -> int:
    """Number of data chunks Rerun reads from ``path`` (0 for a recording with no data)."""
    from rerun.chunk import RrdReader

    try:
        return sum(1 for _ in RrdReader(path).stream())
    except Exception as exc:  # an unreadable stream has nothing usable
        raise RepairError(f"{path} cannot be read back ({type(exc).__name__}: {exc})") from None


def stored_layout(path: Path) -> str | None:
    """The review layout content (JSON) the recording at ``path`` stores, the last one written; None if none."""
    from rerun.chunk import RrdReader

    from app.recording.content import LAYOUT_PROPERTY

    text = None
    for chunk in RrdReader(path).stream().filter(content=f"/__properties/{LAYOUT_PROPERTY}"):
        column = chunk.to_record_batch().column("json")
        rows = [v for v in column.to_pylist() if v]
        text = rows[-1][0] if rows else text
    return text


def keep_one_layout(src: Path, dst: Path) -> bool:
    """Write ``src``'s recording to ``dst`` with only its stored review layout; False (nothing written) if it
    stores none. The chunks are copied as they are (``src`` is already compacted)."""
    import rerun as rr
    from rerun.chunk import RrdReader

    from app.recording.blueprint import review_blueprint
    from app.recording.content import ReviewContent

    text = stored_layout(src)
    if text is None:
        return False
    reader = RrdReader(src)
    entry = reader.recordings()[0]
    rec = rr.RecordingStream(entry.application_id, recording_id=entry.recording_id)
    rec.save(dst)
    rec.send_blueprint(review_blueprint(ReviewContent.from_json(text)), make_active=True, make_default=True)
    rec.send_chunks(reader.stream(store=entry))
    rec.flush()
    rec.disconnect()
    return True


def _optimize_one_layout(src: Path, dst: Path, check_data: bool = True, guard: SignalGuard | None = None) -> None:
    """:func:`optimize` ``src`` into ``dst``, then keep only its stored layout (module docstring).
    ``check_data`` refuses a copy with no data chunks first (RepairError)."""
    optimize(src, dst, guard=guard)
    if check_data and count_chunks(dst) == 0:
        raise RepairError(f"{src} holds no recorded data (it ends inside its header); it was left unchanged")
    single = dst.with_suffix(".layout.rrd")
    try:
        if keep_one_layout(dst, single):
            single.replace(dst)
    finally:
        single.unlink(missing_ok=True)


def verify(path: Path, timeout_s: float = 600.0) -> tuple[bool, str]:
    """``rerun rrd verify PATH``: (accepted, its message)."""
    out = subprocess.run([rerun_cli(), "rrd", "verify", str(path)], capture_output=True, text=True,
                         timeout=timeout_s)
    return out.returncode == 0, (out.stdout + out.stderr).strip()


def repair(src: Path, dst: Path | None = None, check_data: bool = True) -> Path:
    """Repair ``src`` into ``dst`` (None: in place, atomically once the copy is whole); returns the path.

    ``check_data`` reads the copy back and refuses one with no data chunks (off for compacting a finished session).
    """
    check_recording(src)
    if dst is not None:
        if dst.resolve() == src.resolve():
            dst = None
        elif dst.exists():
            raise ConfigError(f"{dst} exists; choose another -o path or remove it first")
    out = src.with_suffix(".repairing.rrd") if dst is None else dst
    with SignalGuard() as guard:  # signals from here on kill the child and wait for the cleanup below
        try:
            _optimize_one_layout(src, out, check_data, guard)
            guard.check()
        except BaseException:  # failed or interrupted: SRC is untouched, drop the partial copy
            out.unlink(missing_ok=True)
            raise
        if dst is None:
            out.replace(src)  # atomic: SRC is the old file or the repaired one, never neither
            return src
    log = src.with_suffix(".commands.jsonl")
    if log.is_file() and not dst.with_suffix(".commands.jsonl").exists():
        shutil.copyfile(log, dst.with_suffix(".commands.jsonl"))
    return dst


def compact(path: Path) -> tuple[int, int]:
    """Compact a finished recording in place (fewer, larger, compressed chunks: about half the size of the
    live file, which flushes every 0.09 s for crash safety); returns its size before and after [bytes]."""
    before = path.stat().st_size
    repair(path, check_data=False)
    return before, path.stat().st_size


def main(argv: list[str]) -> int:
    """Entry point of ``python main.py repair``."""
    p = argparse.ArgumentParser(prog="python main.py repair", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("file", type=Path, help="the .rrd to repair")
    p.add_argument("-o", "--out", type=Path, default=None, help="write the repaired file here (default: in place)")
    args = p.parse_args(argv)
    path = repair(args.file, args.out)
    ok, message = verify(path)
    print(f"repaired: {path} ({'verified' if ok else 'NOT verified: ' + message})")
    return 0 if ok else 1

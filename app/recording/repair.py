"""``python main.py repair FILE [-o OUT]``: make a killed recording whole with Rerun's ``rrd optimize``.

A session killed with SIGKILL leaves an .rrd without its footer (``rerun rrd verify`` rejects it) and
with many small chunks. ``rerun rrd optimize`` reads every complete message, compacts the chunks and
writes a new file with a footer. The Rerun CLI is the one installed next to this Python (the venv's
``bin/rerun``), else ``rerun`` on PATH. Without ``-o`` the repaired file replaces FILE (the original is
kept as FILE.broken until the repaired one is written).

A live recording holds several review layouts (the first tick's, then the final one at close) and
``rrd optimize`` reorders their activation at random, so the repaired or compacted file keeps exactly one:
the layout rebuilt from the content the recording stores (``app.recording.content.LAYOUT_PROPERTY``).
Recordings without it (made before it existed) keep their layouts as they are.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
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


def optimize(src: Path, dst: Path, timeout_s: float = 600.0) -> None:
    """``rerun rrd optimize SRC -o DST``, retried with ``--continue-on-error`` for a torn last message."""
    base = [rerun_cli(), "rrd", "optimize", str(src), "-o", str(dst)]
    out = subprocess.run(base, capture_output=True, text=True, timeout=timeout_s)
    if out.returncode != 0:
        out = subprocess.run([*base, "--continue-on-error"], capture_output=True, text=True, timeout=timeout_s)
    if out.returncode != 0 or not dst.is_file():
        raise RepairError(f"rerun rrd optimize failed on {src} (exit {out.returncode}):\n{out.stderr[-2000:]}")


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


def _optimize_one_layout(src: Path, dst: Path) -> None:
    """:func:`optimize` ``src`` into ``dst``, then keep only its stored layout (module docstring)."""
    optimize(src, dst)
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


def repair(src: Path, dst: Path | None = None) -> Path:
    """Repair ``src`` into ``dst`` (None: in place, keeping ``src`` as ``.broken`` until done); returns the path."""
    if not src.is_file():
        raise ConfigError(f"{src} does not exist; pass the .rrd of the killed session")
    if dst is not None:
        _optimize_one_layout(src, dst)
        return dst
    tmp = src.with_suffix(".repairing.rrd")
    try:
        _optimize_one_layout(src, tmp)
    except BaseException:  # interrupted or failed: SRC is untouched, drop the partial copy
        tmp.unlink(missing_ok=True)
        raise
    src.replace(src.with_suffix(".broken"))
    tmp.replace(src)
    src.with_suffix(".broken").unlink()
    return src


def compact(path: Path) -> tuple[int, int]:
    """Compact a finished recording in place (fewer, larger, compressed chunks: about half the size of the
    live file, which flushes every 0.09 s for crash safety); returns its size before and after [bytes]."""
    before = path.stat().st_size
    repair(path)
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

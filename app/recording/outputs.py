"""Output safety: a session never loses or overwrites data it was not told to.

Checked at start, before any window, device or physics client opens:

* every output path (recording, its command log, metrics, a commands-out file) can be written: its folder exists
  or can be made, and the path is not a folder, a device or under a file;
* no two outputs name the same file, and no output names an input (the URDF, a replayed recording or its log);
* an existing recording is refused unless ``--overwrite`` is given;
* one session at a time records to a path: :class:`OutputLock` holds an exclusive ``flock`` on ``PATH.lock``.

Metrics are written with :func:`write_json_atomic` (a temporary file in the same folder, fsync, rename), so a
reader sees the old file or the whole new one, never a half-written one.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import tempfile
from pathlib import Path
from typing import Any

from app.core.errors import ConfigError


def check_writable(path: Path, flag: str) -> None:
    """Raise a one-line :class:`ConfigError` naming ``flag`` unless ``path`` can be written as a regular file:
    a file is created and removed in its nearest existing folder (permissions alone do not tell: root may
    "write" to /proc, where no file can be made)."""
    if path.is_dir():
        raise ConfigError(f"{flag} {path} is a folder; pass a file path")
    if path.exists() and not path.is_file():
        raise ConfigError(f"{flag} {path} is not a regular file (a device or a socket); pass a file path")
    if path.is_file() and not os.access(path, os.W_OK):
        raise ConfigError(f"{flag} {path} is read-only; pass another path or make it writable")
    parent = path.parent
    for ancestor in (parent, *parent.parents):
        if ancestor.exists():
            if not ancestor.is_dir():
                raise ConfigError(f"{flag} {path}: {ancestor} is a file, not a folder; pass another path")
            _probe(ancestor, path, flag)
            break


def _probe(folder: Path, path: Path, flag: str) -> None:
    """Create and remove a file in ``folder``; ConfigError naming ``flag`` when that fails."""
    try:
        fd, probe = tempfile.mkstemp(prefix=".hmm-probe.", dir=folder)
    except OSError as exc:
        raise ConfigError(f"{flag} {path}: no file can be created in {folder} ({exc.strerror or exc}); pass "
                          "another path") from None
    os.close(fd)
    os.unlink(probe)


def check_outputs(outputs: dict[str, Path | None], inputs: dict[str, Path | None],
                  overwrite: bool = False, existing_refused: tuple[str, ...] = ()) -> None:
    """Validate a session's output paths against each other and its inputs (see the module docstring).

    Args:
        outputs: flag -> path it writes (None: not written).
        inputs: flag -> path it reads (None: none).
        overwrite: allow replacing the files of ``existing_refused``.
        existing_refused: the flags whose existing file is refused without ``overwrite`` (the recording).
    """
    seen: dict[Path, str] = {}
    for flag, path in outputs.items():
        if path is None:
            continue
        check_writable(path, flag)
        key = path.resolve()
        if key in seen:
            raise ConfigError(f"{seen[key]} and {flag} both name {path}; give each output its own file")
        seen[key] = flag
        if flag in existing_refused and path.exists() and not overwrite:
            raise ConfigError(f"{flag} {path} exists; pass --overwrite to replace it, or choose another path")
    for flag, path in inputs.items():
        if path is not None and path.resolve() in seen:
            raise ConfigError(f"{seen[path.resolve()]} would overwrite {flag} {path}; write the output elsewhere")


class OutputLock:
    """An exclusive lock on ``PATH.lock`` for the life of a session (released on close or process exit)."""

    def __init__(self, path: Path, flag: str = "--record") -> None:
        self.path = path.with_name(path.name + ".lock")
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._fd: int | None = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise ConfigError(f"{flag} {path}: its lock file {self.path} cannot be created ({exc.strerror or exc}); "
                              "pass another path") from None
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(self._fd)
            self._fd = None
            raise ConfigError(f"{flag} {path}: another session is writing it now; choose another path") from None
        os.ftruncate(self._fd, 0)
        os.write(self._fd, f"{os.getpid()}\n".encode())

    def close(self) -> None:
        """Release the lock and remove the lock file (idempotent)."""
        if self._fd is not None:
            with contextlib.suppress(OSError):
                self.path.unlink()
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> OutputLock:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def write_json_atomic(path: Path, data: Any, flag: str = "--metrics-out") -> None:
    """Write ``data`` as indented JSON to ``path`` atomically; a failure leaves any old file and says why."""
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)  # as an ordinary new file, not mkstemp's 0600
        with os.fdopen(fd, "w") as fh:
            fh.write(json.dumps(data, indent=2) + "\n")
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        raise ConfigError(f"{flag} {path} could not be written ({exc.strerror or exc}); the data was "
                          "not saved there") from None

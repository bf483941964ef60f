"""One sweep run on a worker: a headless session in a fresh process, in a scratch folder, its files sent back.

This module is what a worker executes (a local pool thread, or a Dask worker, possibly on another machine, that
receives it by value and need not import this project), so it imports only the standard library and returns
plain types. The session is ``python main.py --headless ...`` started from the repository (the collecting
machine's checkout if the worker sees it at the same path, else the worker's working folder); it writes into a
temporary folder laid out like the run's folder, and :func:`execute` returns every file there, so workers need
no filesystem shared with the machine that collects.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[3]  # the repository root (main.py)
TAIL_CHARS = 4000  # of stdout and stderr kept per run
ENV_DEFAULTS = {"SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy", "RERUN_ANALYTICS": "0", "MPLBACKEND": "Agg",
                "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}  # one core per session: runs share the machine
METRICS, COMMANDS, RECORDING = "metrics.json", "commands.jsonl", "session.rrd"


@dataclass(frozen=True)
class RunTask:
    """What a worker needs for one run: its key, session flags, input files and limits.

    ``args`` are (text, relative) pairs: relative texts are paths inside the run folder (input files).
    ``inputs`` are (path inside the run folder, content) pairs.
    """

    key: str
    args: tuple[tuple[str, bool], ...]
    inputs: tuple[tuple[str, bytes], ...] = ()
    record: bool = False
    timeout_s: float = 600.0
    root: str = str(ROOT)  # the repository on the machine that made the task

    def argv(self, run_dir: Path) -> list[str]:
        """The session's command line with the run's files in ``run_dir`` (without the interpreter)."""
        out = ["main.py", "--headless", "--no-progress"]
        out += [str(run_dir / text) if relative else text for text, relative in self.args]
        out += ["--metrics-out", str(run_dir / METRICS), "--commands-out", str(run_dir / COMMANDS)]
        return out + (["--record", str(run_dir / RECORDING)] if self.record else [])


@dataclass(frozen=True)
class RunOutcome:
    """A finished run as the worker saw it: ``error`` is None for a complete session."""

    key: str
    error: str | None
    returncode: int | None  # None: killed on timeout
    wall_s: float
    host: str
    files: dict[str, bytes] = field(default_factory=dict)  # path inside the run folder -> content
    scratch: str = ""  # the folder the session ran in (its output names it; the collector renames it)


def _error(returncode: int | None, stderr: str, files: dict[str, bytes], timeout_s: float) -> str | None:
    if returncode is None:
        return f"timed out after {timeout_s:g} s; raise [sweep] timeout_s or shorten the session (duration)"
    lines = [line for line in stderr.splitlines() if line.strip()]
    if returncode != 0:
        said = [line for line in lines if line.startswith("error:")] or lines or [f"exit status {returncode}"]
        return f"exit status {returncode}: {said[-1]}"
    if METRICS not in files:
        return "the session exited 0 but wrote no metrics file"
    try:
        stop = json.loads(files[METRICS]).get("stop_signal")
    except (json.JSONDecodeError, UnicodeDecodeError):
        return "the session wrote a metrics file that is not JSON"
    return f"interrupted by signal {stop}" if stop is not None else None


def repository(task: RunTask) -> Path | None:
    """The checkout to start the session from: the task's own if this machine has it, else the working folder."""
    for folder in (Path(task.root), Path.cwd()):
        if (folder / "main.py").is_file() and (folder / "app").is_dir():
            return folder
    return None


def execute(task: RunTask) -> dict[str, Any]:
    """Run ``task``'s session to completion (or its timeout); the fields of a :class:`RunOutcome`, never raises."""
    root = repository(task)
    if root is None:
        return {"key": task.key, "error": f"no checkout of the simulator at {task.root} or in {Path.cwd()} on "
                f"{socket.gethostname()}; start the worker from the repository root", "returncode": None,
                "wall_s": 0.0, "host": socket.gethostname(), "files": {}}
    with tempfile.TemporaryDirectory(prefix=f"sweep-{task.key}-") as scratch:
        run_dir = Path(scratch)
        for rel, content in task.inputs:
            (run_dir / rel).parent.mkdir(parents=True, exist_ok=True)
            (run_dir / rel).write_bytes(content)
        env = {**ENV_DEFAULTS, **os.environ}
        start = time.perf_counter()
        try:
            proc = subprocess.run([sys.executable, *task.argv(run_dir)], cwd=root, env=env, capture_output=True,
                                  text=True, errors="replace", timeout=task.timeout_s, stdin=subprocess.DEVNULL)
            returncode, stdout, stderr = proc.returncode, proc.stdout, proc.stderr
        except subprocess.TimeoutExpired as exc:
            returncode = None
            stdout, stderr = (_text(exc.stdout), _text(exc.stderr))
        wall = time.perf_counter() - start
        inputs = {rel for rel, _ in task.inputs}
        files = {p.relative_to(run_dir).as_posix(): p.read_bytes() for p in sorted(run_dir.rglob("*"))
                 if p.is_file() and p.relative_to(run_dir).as_posix() not in inputs}
    files["stdout.txt"] = stdout[-TAIL_CHARS:].encode()
    files["stderr.txt"] = stderr[-TAIL_CHARS:].encode()
    return {"key": task.key, "error": _error(returncode, stderr, files, task.timeout_s), "returncode": returncode,
            "wall_s": wall, "host": socket.gethostname(), "files": files, "scratch": scratch}


def _text(data: bytes | str | None) -> str:
    if data is None:
        return ""
    return data if isinstance(data, str) else data.decode(errors="replace")

"""Run a sweep's missing runs on a backend and store each one in ``OUT/runs/KEY/``.

Backends (:data:`BACKENDS`) are context managers that give a ``submit(task) -> Future`` function:

* ``pool`` (default): N runs at a time on this machine; each run is a session process supervised by a pool
  thread (a thread, not a process, waits on each child: nothing else happens in the supervisor);
* ``dask``: the runs are submitted to a ``dask.distributed`` scheduler (``dask scheduler`` / ``dask worker``
  started by hand, over SSH or by a job queue). The worker code travels by value, so the scheduler and workers
  need only the project's Python packages, and a checkout to start sessions from (see :mod:`.task`).

A run folder appears only once its run has ended (written aside, then renamed): ``status.json`` says whether it
succeeded and why not; a re-run skips the runs whose folder says they succeeded and runs the others again.
"""

from __future__ import annotations

import functools
import json
import shutil
import sys
import time
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor, as_completed
from contextlib import AbstractContextManager, contextmanager
from pathlib import Path
from typing import Any, TextIO

from app.core.errors import HmmError
from app.tools.sweep.progress import SweepProgress
from app.tools.sweep.spec import InputFile, Run, SweepSpec
from app.tools.sweep.task import RunOutcome, RunTask, execute

STATUS = "status.json"
TEXTS = ("stdout.txt", "stderr.txt")  # a run's output tails; the scratch folder they name becomes the run folder


class SweepError(HmmError):
    """The sweep cannot run where it was asked to (an unreachable scheduler, a bad worker count)."""


Submit = Callable[[RunTask], Future]


@contextmanager
def local_pool(workers: int) -> Iterator[Submit]:
    """``workers`` sessions at a time on this machine."""
    if workers < 1:
        raise SweepError(f"--workers must be at least 1, got {workers}")
    with ThreadPoolExecutor(max_workers=workers, thread_name_prefix="sweep") as pool:
        yield lambda task: pool.submit(execute, task)


class ByValue:
    """A callable that unpickles as ``fn`` pickled by value (cloudpickle): a Dask scheduler or worker that cannot
    import this project can still run it (it only needs cloudpickle, which Dask brings)."""

    def __init__(self, fn: Callable[[], Any]) -> None:
        self.fn = fn

    def __call__(self) -> Any:
        return self.fn()

    def __reduce__(self) -> tuple[Any, ...]:
        import cloudpickle

        from app.tools.sweep import task

        cloudpickle.register_pickle_by_value(task)
        return cloudpickle.loads, (cloudpickle.dumps(self.fn),)


@contextmanager
def dask_cluster(address: str) -> Iterator[Submit]:
    """The workers of the Dask scheduler at ``address`` (``tcp://HOST:8786``); as many runs as their threads."""
    from distributed import Client

    try:
        client = Client(address, timeout="10s")
    except (OSError, ValueError) as exc:
        raise SweepError(f"cannot reach the Dask scheduler at {address!r} ({exc}); start one with `dask scheduler` "
                         "and workers with `dask worker ADDRESS` from the repository root") from None
    with client:
        if not client.scheduler_info().get("workers"):
            print(f"sweep: the scheduler at {address} has no workers yet; runs start when `dask worker {address}` "
                  "joins", file=sys.stderr)
        executor = client.get_executor(pure=False)
        yield lambda task: executor.submit(ByValue(functools.partial(execute, task)))


BACKENDS: dict[str, Callable[[Any], AbstractContextManager[Submit]]] = {"pool": local_pool, "dask": dask_cluster}


def run_dir(out: Path, run: Run) -> Path:
    """The folder of ``run`` under the sweep's output folder."""
    return out / "runs" / run.key


def read_status(folder: Path) -> dict[str, Any] | None:
    """A run folder's status (None: the run has not ended there)."""
    try:
        return json.loads((folder / STATUS).read_text())
    except (OSError, json.JSONDecodeError):
        return None


def succeeded(out: Path, run: Run) -> bool:
    """True when ``run`` already ended successfully under ``out`` (a re-run skips it)."""
    status = read_status(run_dir(out, run))
    return bool(status and status.get("ok"))


def make_task(run: Run, timeout_s: float) -> RunTask:
    """The worker's view of ``run``: flags, input files (their content) and limits."""
    inputs = tuple((v.relative, v.source.read_bytes()) for _, v in run.settings if isinstance(v, InputFile))
    return RunTask(run.key, tuple(run.args()), inputs, run.record, timeout_s)


def store(out: Path, run: Run, task: RunTask, outcome: RunOutcome) -> dict[str, Any]:
    """Write the run's folder (files, inputs, argv, status) aside, then move it into place; returns the status."""
    final = run_dir(out, run)
    partial = final.with_name(f".{run.key}.partial")
    shutil.rmtree(partial, ignore_errors=True)
    for rel, content in (*task.inputs, *outcome.files.items()):
        if rel in TEXTS and outcome.scratch:
            content = content.replace(outcome.scratch.encode(), str(final.resolve()).encode())
        (partial / rel).parent.mkdir(parents=True, exist_ok=True)
        (partial / rel).write_bytes(content)
    settings = {k: v.relative if isinstance(v, InputFile) else v for k, v in run.settings}
    (partial / "argv.json").write_text(json.dumps(
        {"cwd": "the repository root", "argv": ["python", *task.argv(final.resolve())], "settings": settings,
         "inputs": {k: str(v.source) for k, v in run.settings if isinstance(v, InputFile)}}, indent=2) + "\n")
    status = {"key": run.key, "index": run.index, "ok": outcome.error is None, "error": outcome.error,
              "returncode": outcome.returncode, "wall_s": outcome.wall_s, "host": outcome.host,
              "finished_at": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
    (partial / STATUS).write_text(json.dumps(status, indent=2) + "\n")
    shutil.rmtree(final, ignore_errors=True)
    partial.rename(final)
    return status


def _failure(run: Run, exc: BaseException) -> RunOutcome:
    """The outcome of a run whose worker raised (a lost Dask worker, a full disk): recorded like a failed run."""
    first = (str(exc).strip().splitlines() or [""])[0]
    return RunOutcome(run.key, f"the worker failed: {type(exc).__name__}: {first}", None, 0.0, "?",
                      {"stderr.txt": repr(exc).encode()})


def run_sweep(spec: SweepSpec, out: Path, submit: Submit, stream: TextIO | None = None) -> dict[str, int]:
    """Run every run of ``spec`` that has not succeeded under ``out``; returns counts (ran, failed, skipped).

    A failing run is stored with its error and the sweep goes on. Ctrl-C cancels the runs not started yet; the
    sessions already running get the signal too and stop, unstored, so the next invocation runs them again.
    """
    out.mkdir(parents=True, exist_ok=True)
    (out / "runs").mkdir(exist_ok=True)
    todo = [run for run in spec.runs if not succeeded(out, run)]
    progress = SweepProgress(len(todo), len(spec.runs) - len(todo), stream)
    progress.start()
    tasks = {run.key: make_task(run, spec.timeout_s) for run in todo}
    futures: dict[Future, Run] = {submit(tasks[run.key]): run for run in todo}
    failed = 0
    try:
        for future in as_completed(futures):
            run = futures[future]
            exc = future.exception()
            outcome = _failure(run, exc) if exc is not None else RunOutcome(**future.result())
            status = store(out, run, tasks[run.key], outcome)
            failed += not status["ok"]
            progress.update(failed=not status["ok"])
    finally:
        for future in futures:
            future.cancel()
        progress.close()
    return {"ran": len(todo), "failed": failed, "skipped": len(spec.runs) - len(todo)}

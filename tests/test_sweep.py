"""Sweeps end to end: real headless sessions on the local pool and on a Dask LocalCluster on 127.0.0.1."""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from app.core.errors import ConfigError
from app.tools.sweep.main import main
from app.tools.sweep.results import VOLATILE, collect, columns, read_table, write_table
from app.tools.sweep.runner import SweepError, dask_cluster, local_pool, run_sweep
from app.tools.sweep.spec import load_spec

BASE = '[base]\nworld = "empty"\nactuators = "ideal"\nduration = 0.3\n'


def spec_of(folder: Path, text: str, name: str = "s.toml"):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / name).write_text(text)
    return load_spec(folder / name)


def sweep(spec, out: Path, workers: int = 2) -> dict[str, int]:
    with local_pool(workers) as pool:
        return run_sweep(spec, out, pool, io.StringIO())


def stable(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in VOLATILE} for r in rows]


def test_local_pool_and_dask_cluster_give_the_same_table(tmp_path):
    from distributed import LocalCluster

    spec = spec_of(tmp_path, BASE + '[axes]\nresolver = ["dls"]\nmax-linear = [0.1, 0.25]\n')
    assert sweep(spec, tmp_path / "pool") == {"ran": 2, "failed": 0, "skipped": 0}
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False, protocol="tcp", host="127.0.0.1",
                      dashboard_address=None) as cluster, dask_cluster(cluster.scheduler_address) as submit:
        assert run_sweep(spec, tmp_path / "dask", submit, io.StringIO())["failed"] == 0
    pool_rows, dask_rows = collect(spec, tmp_path / "pool"), collect(spec, tmp_path / "dask")
    assert [r["status"] for r in pool_rows] == ["ok"] * 2
    assert [(r["resolver"], r["max-linear"]) for r in pool_rows] == [("dls", 0.1), ("dls", 0.25)]
    assert all(r["sim_time_s"] == pytest.approx(0.3) and r["end_reason"] == "duration" for r in pool_rows)
    assert pool_rows[0]["tool_path_m"] < pool_rows[1]["tool_path_m"]  # the axis reached the sessions
    assert stable(pool_rows) == stable(dask_rows)
    for name in ("pool", "dask"):
        write_table(collect(spec, tmp_path / name), tmp_path / name, columns(spec))
    assert stable(read_table(tmp_path / "pool" / "results.parquet")) == stable(
        read_table(tmp_path / "dask" / "results.parquet"))
    run = tmp_path / "dask" / pool_rows[0]["run_dir"]
    argv = json.loads((run / "argv.json").read_text())["argv"]
    assert argv[argv.index("--metrics-out") + 1] == str((run / "metrics.json").resolve())
    assert json.loads((run / "commands.jsonl").read_text().split("\n", 1)[0])["format"] == "hmm-commands"
    assert "end: duration" in (run / "stdout.txt").read_text()


def test_cli_on_a_dask_scheduler_and_worker_started_outside_the_repository(tmp_path):
    """`dask scheduler` and `dask worker` processes whose Python path does not hold this project run the sweep."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    address_file = tmp_path / "scheduler.json"
    common = ["--no-dashboard", "--host", "127.0.0.1"]
    scheduler = subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--port", "0", "--scheduler-file",
                                  str(address_file), *common], cwd=tmp_path, env=env, stderr=subprocess.DEVNULL)
    worker = None
    try:
        deadline = time.monotonic() + 60
        while not address_file.is_file() and time.monotonic() < deadline:
            time.sleep(0.1)
        worker = subprocess.Popen([sys.executable, "-m", "dask", "worker", "--scheduler-file", str(address_file),
                                   "--nthreads", "2", "--no-nanny", *common], cwd=tmp_path, env=env,
                                  stderr=subprocess.DEVNULL)
        address = json.loads(address_file.read_text())["address"]
        spec_of(tmp_path / "spec", BASE + '[axes]\nmax-linear = [0.1, 0.25]\n')
        assert main([str(tmp_path / "spec" / "s.toml"), "--scheduler", address, "--out", str(tmp_path / "out")]) == 0
    finally:
        for process in (worker, scheduler):
            if process is not None:
                process.terminate()
                process.wait(timeout=30)
    rows = read_table(tmp_path / "out" / "results.parquet")
    assert [(r["status"], r["max-linear"], r["end_reason"]) for r in rows] == [("ok", 0.1, "duration"),
                                                                               ("ok", 0.25, "duration")]


def test_resume_runs_only_what_is_missing_and_failed_runs_are_recorded(tmp_path):
    out = tmp_path / "out"
    first = spec_of(tmp_path, BASE + '[axes]\nresolver = ["seed", "nope"]\n')
    assert sweep(first, out) == {"ran": 2, "failed": 1, "skipped": 0}
    ok, bad = collect(first, out)
    assert ok["status"] == "ok" and ok["error"] is None
    assert bad["status"] == "failed" and "unknown resolver 'nope'" in bad["error"] and bad["success"] is None
    finished = (out / ok["run_dir"] / "status.json").read_text()

    grown = spec_of(tmp_path, BASE + '[axes]\nresolver = ["seed", "nope", "dls"]\n')
    assert sweep(grown, out) == {"ran": 2, "failed": 1, "skipped": 1}  # dls and the failed one again
    assert (out / ok["run_dir"] / "status.json").read_text() == finished  # untouched
    assert [r["status"] for r in collect(grown, out)] == ["ok", "failed", "ok"]
    assert sweep(grown, out) == {"ran": 1, "failed": 1, "skipped": 2}


def test_a_run_over_its_time_limit_is_stopped_and_recorded(tmp_path):
    spec = spec_of(tmp_path, '[sweep]\ntimeout_s = 0.05\n' + BASE + '[axes]\nseed = [0]\n')
    assert sweep(spec, tmp_path / "out", workers=1) == {"ran": 1, "failed": 1, "skipped": 0}
    (row,) = collect(spec, tmp_path / "out")
    assert row["error"].startswith("timed out after 0.05 s")


def test_replayed_command_log_and_recording_are_kept_in_the_run_folder(tmp_path):
    first = spec_of(tmp_path, '[sweep]\nrecord = true\n' + BASE + '[axes]\nseed = [0]\n')
    sweep(first, tmp_path / "a", workers=1)
    (recorded,) = collect(first, tmp_path / "a")
    log = tmp_path / "a" / recorded["run_dir"] / "commands.jsonl"
    assert (tmp_path / "a" / recorded["run_dir"] / "session.rrd").stat().st_size > 0
    replay = spec_of(tmp_path / "b", f'[base]\nworld = "empty"\nactuators = "ideal"\ndriver = "replay"\n'
                     f'[axes]\nreplay-from = ["{log}"]\nresolver = ["seed"]\n')
    assert sweep(replay, tmp_path / "b", workers=1)["failed"] == 0
    (row,) = collect(replay, tmp_path / "b")
    folder = tmp_path / "b" / row["run_dir"]
    copied = next((folder / "inputs").rglob("commands.jsonl"))
    assert copied.read_bytes() == log.read_bytes()
    assert row["replay-from"] == str(log) and row["end_reason"] == "driver_finished"
    assert row["tool_path_m"] == pytest.approx(recorded["tool_path_m"], rel=1e-9)


def test_cli_writes_table_report_and_plots_and_exits_1_on_a_failed_run(tmp_path):
    spec_of(tmp_path, BASE + '[axes]\nresolver = ["seed", "nope"]\nseed = [0]\n')
    out = tmp_path / "out"
    assert main([str(tmp_path / "s.toml"), "--workers", "2", "--out", str(out)]) == 1
    rows = read_table(out / "results.parquet")
    assert [r["status"] for r in rows] == ["ok", "failed"]
    assert (out / "results.csv").read_text().splitlines()[0].startswith('"run","index","status","error","resolver"')
    report = (out / "report.md").read_text()
    assert "## By resolver" in report and "unknown resolver 'nope'" in report
    assert (out / "axis_resolver.png").stat().st_size > 0 and (out / "axis_seed.png").stat().st_size > 0
    spec_of(tmp_path, BASE + '[axes]\nresolver = ["seed"]\nseed = [0]\n', "ok.toml")
    assert main([str(tmp_path / "ok.toml"), "--out", str(out)]) == 0  # finished before: nothing to run


def test_where_to_run_is_checked_before_any_run(tmp_path):
    spec_of(tmp_path, BASE + '[axes]\nseed = [0]\n')
    with pytest.raises(SweepError, match="at least 1"), local_pool(0):
        pass
    with pytest.raises(SweepError, match="cannot reach the Dask scheduler at 'nowhere'"), dask_cluster("nowhere"):
        pass
    with pytest.raises(ConfigError, match="give one of the two"):
        main([str(tmp_path / "s.toml"), "--workers", "2", "--scheduler", "tcp://127.0.0.1:8786"])

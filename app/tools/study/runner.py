"""Run one participant's round: each trial a normal session (a ``python main.py`` subprocess), questions between.

Layout of the output folder ``OUT`` (nothing in it is ever overwritten)::

    OUT/design.json                    every round's Latin square and each participant's trial list
    OUT/plans/<sha256[:12]>.toml       each plan version the study ran with
    OUT/<round>/<participant>/participant.json     the profile
        NN-<condition>.rrd / .commands.jsonl / .metrics.json / .log   the session's recording, commands, metrics
        NN-<condition>.answers.json    the trial record: condition, argv, metrics summary, TLX and comments
        final.answers.json             the overall questions and SUS, after the last trial
        aborted/                       files of trials that were interrupted (kept, renamed .attemptK)

A trial is finished when its ``.answers.json`` exists; a rerun of the same command resumes at the first
unfinished one. Interrupted sessions (Ctrl-C, a crash: no metrics, or metrics with a ``stop_signal``) are moved to
``aborted/`` and run again; a session that ended but whose questions were not answered is only asked again.
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from app.core.config import ROOT
from app.core.errors import ConfigError, HmmError
from app.tools.study.answering import Answerer
from app.tools.study.entities import Interface, Round
from app.tools.study.plan import StudyPlan
from app.tools.study.questionnaires import tlx_overall
from app.tools.study.schedule import Trial, design, schedule
from app.tools.study.virtual import SkillProfile

METRIC_KEYS = ("success", "completion_time_s", "collisions", "peak_contact_force_N", "end_reason", "sim_time_s",
               "tool_path_m", "time_to_grasp_s", "drops", "stop_signal")


class TrialFailed(HmmError):
    """A trial's session exited with an error; the message names its log and how to retry."""


@dataclass(frozen=True)
class Launch:
    """How sessions start: ``driver`` replaces each interface's (dry-run: scripted), ``skill`` adds a virtual
    participant's flags, ``flags`` come last, ``max_duration_s`` caps every trial [s], ``echo`` tees the output."""

    driver: str | None = None
    skill: SkillProfile | None = None
    flags: tuple[str, ...] = ()
    max_duration_s: float | None = None
    echo: bool = True


def write_new(path: Path, data: Any) -> None:
    """Write JSON to ``path`` atomically, refusing to replace an existing file."""
    tmp = path.with_name(path.name + f".{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n")
    try:
        os.link(tmp, path)
    except FileExistsError:
        raise ConfigError(f"{path} exists and is never overwritten; move it away or choose another --out") from None
    finally:
        tmp.unlink()


def ensure_design(plan: StudyPlan, out: Path) -> dict[str, Any]:
    """Write ``OUT/design.json`` (or check the plan still yields it, adding new participants) and keep the plan."""
    out.mkdir(parents=True, exist_ok=True)
    new, path = design(plan), out / "design.json"
    if path.is_file():
        old = json.loads(path.read_text())
        fix = f"restore the plan or pass --out NEW_FOLDER (the existing {path} is kept)"
        if old["conditions"] != new["conditions"]:
            raise ConfigError(f"{plan.path} no longer has the conditions of {path}; {fix}")
        for name, rnd in new["rounds"].items():
            kept = old["rounds"].setdefault(name, {**rnd, "participants": {}})
            for pid, entry in rnd["participants"].items():
                if kept["participants"].setdefault(pid, entry) != entry:
                    raise ConfigError(f"{plan.path} gives {pid} another trial order in round {name} than {path}; {fix}")
            kept["balanced"] = len(kept["participants"]) % kept["rows"] == 0
        new = old
    tmp = path.with_name("design.json.tmp")
    tmp.write_text(json.dumps(new, indent=2) + "\n")
    os.replace(tmp, path)  # same content for every existing entry (checked above); new ones added
    if plan.path is not None:
        text = plan.path.read_bytes()
        copy = out / "plans" / f"{hashlib.sha256(text).hexdigest()[:12]}.toml"
        copy.parent.mkdir(exist_ok=True)
        if not copy.exists():
            copy.write_bytes(text)
    return new


class TrialFiles:
    """The files of one trial in a participant's folder."""

    def __init__(self, folder: Path, stem: str) -> None:
        self.folder, self.stem = folder, stem
        self.rrd, self.metrics = folder / f"{stem}.rrd", folder / f"{stem}.metrics.json"
        self.log, self.answers = folder / f"{stem}.log", folder / f"{stem}.answers.json"

    def leftovers(self) -> list[Path]:
        return sorted(p for p in self.folder.glob(f"{self.stem}.*") if p != self.answers)

    def finished_session(self) -> dict[str, Any] | None:
        """The metrics of a session that ended by itself (not interrupted), else None."""
        try:
            metrics = json.loads(self.metrics.read_text())
        except (OSError, ValueError):
            return None
        return metrics if isinstance(metrics, dict) and not metrics.get("stop_signal") else None

    def set_aside(self) -> list[Path]:
        """Move this trial's leftovers to ``aborted/`` as ``STEM.attemptK.SUFFIX``; returns the new paths."""
        moved = []
        aborted = self.folder / "aborted"
        k = 1
        while any(aborted.glob(f"{self.stem}.attempt{k}.*")):
            k += 1
        for p in self.leftovers():
            aborted.mkdir(exist_ok=True)
            moved.append(p.rename(aborted / f"{self.stem}.attempt{k}{p.name[len(self.stem):]}"))
        return moved


def _without_driver_flags(iface: Interface) -> tuple[str, ...]:
    """The interface's flags less those of its own driver (a dry-run replaces the driver with the scripted one,
    and the session refuses another driver's flags)."""
    from app.core.settings import flag_names
    from drivers import get_driver_plugin

    plugin = get_driver_plugin(iface.driver)
    names = set(flag_names(plugin.config_class)) if plugin.config_class is not None else set()
    out, skip_value = [], False
    for token in iface.flags:
        if skip_value:
            skip_value = False
            if not token.startswith("--"):
                continue
        if token.split("=", 1)[0] in names:
            skip_value = "=" not in token
            continue
        out.append(token)
    return tuple(out)


def trial_argv(plan: StudyPlan, rnd: Round, trial: Trial, files: TrialFiles, launch: Launch) -> list[str]:
    """The ``python main.py`` command of one trial (run from the repository root)."""
    cond = trial.condition
    iface, task = plan.interface(rnd, cond.interface), plan.task(cond.task)
    duration = task.duration_s or plan.duration_s
    if launch.max_duration_s is not None:
        duration = min(duration, launch.max_duration_s)
    own = iface.flags if not launch.driver or launch.driver == iface.driver else _without_driver_flags(iface)
    flags = (*plan.flags, *own, *task.flags, *plan.factor_flags(cond))
    skill = launch.skill.on(iface).flags(flags) if launch.skill is not None else []
    return [sys.executable, "main.py", "--world", task.world, "--driver", launch.driver or iface.driver,
            "--record", str(files.rrd), "--metrics-out", str(files.metrics), "--duration", f"{duration:g}",
            "--seed", str(trial.seed), *flags, *skill, *launch.flags]


def _session(argv: list[str], log: Path, echo: bool) -> int:
    """Run a session; its output goes to ``log`` (and the terminal). Ctrl-C stops it cleanly and re-raises."""
    with open(log, "x") as out:
        proc = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                env={**os.environ, "PYTHONUNBUFFERED": "1"},  # its output shows as it comes
                                start_new_session=True)  # Ctrl-C reaches the runner only; it forwards one SIGINT
        try:
            for line in proc.stdout:
                out.write(line)
                if echo:
                    print(line, end="", flush=True)
            return proc.wait()
        except KeyboardInterrupt:
            proc.send_signal(signal.SIGINT)  # the session ends after its tick and writes its metrics
            try:
                out.write(proc.communicate(timeout=60)[0] or "")
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
            raise


def _summary(metrics: dict[str, Any]) -> dict[str, Any]:
    track = metrics.get("twist_tracking") or {}
    return {**{k: metrics.get(k) for k in METRIC_KEYS},
            "mean_cosine": track.get("mean_cosine"), "off_axis_ratio": track.get("off_axis_ratio")}


def run_trial(plan: StudyPlan, rnd: Round, pid: str, trial: Trial, folder: Path, launch: Launch,
              answerer: Answerer, total: int) -> dict[str, Any]:
    """Run (or finish) one unfinished trial and write its answers file; returns the record written."""
    files = TrialFiles(folder, trial.stem)
    cond = trial.condition
    iface, task = plan.interface(rnd, cond.interface), plan.task(cond.task)
    title = f"{iface.title} on {task.title}" + "".join(f", {f} {lv}" for f, lv in cond.levels)
    metrics, record = files.finished_session(), {"argv": None, "returncode": None, "resumed": True}
    if metrics is None:
        files.set_aside()
        argv = trial_argv(plan, rnd, trial, files, launch)
        answerer.ready(f"{pid}, trial {trial.index} of {total}{' (practice)' if trial.practice else ''}: {title}. "
                       "Start the session?")
        started = time.time()
        code = _session(argv, files.log, launch.echo)
        metrics = files.finished_session()
        if metrics is None and files.metrics.is_file():
            raise KeyboardInterrupt("the session was stopped by a signal")  # paused; the rerun sets it aside
        if code != 0 or metrics is None:
            last = files.log.read_text().strip().splitlines()[-1:] or ["(no output)"]
            raise TrialFailed(f"trial {trial.stem} exited with code {code}: {last[0]} (log: {files.log}); fix that "
                              "and run the same command again to retry this trial")
        record = {"argv": argv, "returncode": code, "resumed": False, "started_unix_s": started,
                  "wall_s": time.time() - started}
    answers = None
    if not trial.practice:
        answers = answerer.trial(f"Trial {trial.index}: {title}", metrics, task.title)
        answers["tlx_overall"] = tlx_overall(answers["tlx"])
    record = {"participant": pid, "round": rnd.name, "trial": trial.to_json(), "interface_label": iface.title,
              "task_label": task.title, **record, "files": {k: getattr(files, k).name for k in ("rrd", "metrics",
                                                                                                 "log")},
              "metrics": _summary(metrics), "answers": answers, "answered_unix_s": time.time()}
    write_new(files.answers, record)
    m = record["metrics"]
    print(f"{pid} {rnd.name} trial {trial.index}/{total} {cond.id}{' (practice)' if trial.practice else ''}: "
          f"{m['end_reason']} at {m['sim_time_s']:.1f} s, success {m['success']}, collisions {m['collisions']}",
          flush=True)
    return record


def run_participant(plan: StudyPlan, rnd: Round, pid: str, out: Path, launch: Launch, answerer: Answerer,
                    profile: dict[str, Any]) -> dict[str, int]:
    """Run participant ``pid``'s unfinished trials of ``rnd``, then the final questions; returns counts."""
    trials = schedule(plan, rnd, pid)
    ensure_design(plan, out)
    folder = out / rnd.name / pid
    final = folder / "final.answers.json"
    if final.exists():
        raise ConfigError(f"{pid} has finished round {rnd.name} ({final} exists); pass another --round or "
                          "--participant (nothing was changed)")
    folder.mkdir(parents=True, exist_ok=True)
    if not (folder / "participant.json").exists():
        write_new(folder / "participant.json", profile)
    done = sum(TrialFiles(folder, t.stem).answers.exists() for t in trials)
    for trial in trials:
        if not TrialFiles(folder, trial.stem).answers.exists():
            run_trial(plan, rnd, pid, trial, folder, launch, answerer, len(trials))
    records = [json.loads(TrialFiles(folder, t.stem).answers.read_text()) for t in trials if not t.practice]
    interfaces = {c: plan.interface(rnd, c).title for c in dict.fromkeys(t.condition.interface for t in trials)}
    tlx: dict[str, list[float]] = {}
    for r in records:
        tlx.setdefault(r["trial"]["interface"], []).append(r["answers"]["tlx_overall"])
    answers = answerer.final(interfaces, {k: sum(v) / len(v) for k, v in tlx.items()})
    write_new(final, {"participant": pid, "round": rnd.name, "interfaces": interfaces, **answers,
                      "answered_unix_s": time.time()})
    return {"skipped": done, "run": len(trials) - done}

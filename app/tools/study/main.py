"""``python main.py study run|dry-run|report|design ...``: operator trials end to end (see docs/study.md).

* ``run PLAN --participant ID``: one participant's next unfinished round, trial by trial, questions between;
  rerun the same command after a crash or Ctrl-C to resume at the next unfinished trial.
* ``dry-run PLAN --participants N``: the whole study headless with N virtual participants (the scripted
  operator with a skill profile each, generated answers), then the report: to rehearse a plan, and for CI.
* ``report DIR``: statistics, plots, Markdown and HTML of a study folder.
* ``design PLAN``: print every participant's trial order (the balanced Latin square) without running anything.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from app.core.errors import ConfigError
from app.tools.study.answering import Form, TerminalForm
from app.tools.study.plan import StudyPlan, load_plan
from app.tools.study.schedule import design

FORMS = ("auto", "terminal", "pygame")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python main.py study", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run one participant's trials")
    run.add_argument("plan", type=Path, help="study plan (TOML)")
    run.add_argument("--participant", required=True, help="participant id from the plan")
    run.add_argument("--round", default=None, help="round name (default: the participant's first unfinished one)")
    run.add_argument("--out", type=Path, default=None, help="study folder (default: the plan's study.output)")
    run.add_argument("--form", choices=FORMS, default="auto",
                     help="where questions are asked: pygame window if a display is available (auto), or terminal")
    dry = sub.add_parser("dry-run", help="rehearse the study with virtual participants, then report")
    dry.add_argument("plan", type=Path, help="study plan (TOML)")
    dry.add_argument("--participants", type=int, default=4, help="number of virtual participants (default 4)")
    dry.add_argument("--out", type=Path, default=None, help="study folder (default: study.output + '-dry-run')")
    dry.add_argument("--duration", type=float, default=120.0, metavar="S",
                     help="cap [s] of simulated time per trial (default 120; the plan's caps apply if shorter)")
    dry.add_argument("--actuators", default="ideal", help="actuator backend of the sessions (default ideal)")
    dry.add_argument("--seed", type=int, default=None, help="virtual participants' seed (default: study.seed)")
    dry.add_argument("--with-cameras", action="store_true",
                     help="keep the plan's --cameras (default: none rendered; virtual operators do not look)")
    rep = sub.add_parser("report", help="statistics, plots, Markdown and HTML of a study folder")
    rep.add_argument("folder", type=Path, help="the study folder (design.json, one folder per round)")
    rep.add_argument("--out", type=Path, default=None, help="report folder (default FOLDER/report)")
    des = sub.add_parser("design", help="print the counterbalanced trial order of every participant")
    des.add_argument("plan", type=Path, help="study plan (TOML)")
    return p


def _next_round(plan: StudyPlan, out: Path, pid: str) -> str:
    plan.participant(pid)
    for rnd in plan.rounds:
        if pid in plan.round_participants(rnd) and not (out / rnd.name / pid / "final.answers.json").exists():
            return rnd.name
    raise ConfigError(f"{pid} has finished every round of {plan.path} in {out}; pass another --participant or --out")


def _form(choice: str) -> Form:
    from app.tools.study.form import PygameForm, has_display

    if choice == "pygame" or (choice == "auto" and has_display()):
        return PygameForm()
    return TerminalForm()


def _run(args: argparse.Namespace) -> int:
    from app.tools.study.answering import FormAnswerer
    from app.tools.study.runner import Launch, run_participant

    plan = load_plan(args.plan)
    out = args.out or plan.output
    rnd = plan.round(args.round or _next_round(plan, out, args.participant))
    form = _form(args.form)
    try:
        counts = run_participant(plan, rnd, args.participant, out, Launch(), FormAnswerer(form),
                                 plan.participant(args.participant).profile())
    except (KeyboardInterrupt, EOFError):
        print(f"\nstudy paused; run the same command to resume {args.participant} at the next unfinished trial")
        return 130
    finally:
        form.close()
    print(f"{args.participant} finished round {rnd.name} ({counts['run']} trials now, {counts['skipped']} before); "
          f"report: python main.py study report {out}")
    return 0


def virtual_plan(plan: StudyPlan, n: int, seed: int):
    """``plan`` with N virtual participants (rounds with a participant list keep its size); and their skills."""
    from app.tools.study.virtual import virtual_participants

    people = virtual_participants(n, seed)
    ids = [p.id for p, _ in people]
    rounds = tuple(dataclasses.replace(r, participants=tuple(ids[:len(r.participants)])) for r in plan.rounds)
    return dataclasses.replace(plan, participants=tuple(p for p, _ in people), rounds=rounds), dict(
        (p.id, s) for p, s in people)


def _dry_run(args: argparse.Namespace) -> int:
    from app.tools.study.report import build_report
    from app.tools.study.runner import Launch, ensure_design, run_participant
    from app.tools.study.virtual import VirtualAnswers

    plan = load_plan(args.plan)
    seed = plan.seed if args.seed is None else args.seed
    vplan, skills = virtual_plan(plan, args.participants, seed)
    out = args.out or plan.output.with_name(plan.output.name + "-dry-run")
    ensure_design(vplan, out)  # refuses a folder written by another plan before anything runs
    try:
        for rnd in vplan.rounds:
            for pid in vplan.round_participants(rnd):
                if (out / rnd.name / pid / "final.answers.json").exists():
                    continue
                launch = Launch(driver="scripted", skill=skills[pid], max_duration_s=args.duration, echo=False,
                                flags=("--headless", "--actuators", args.actuators, "--no-progress",
                                       *(() if args.with_cameras else ("--cameras", "none"))))
                run_participant(vplan, rnd, pid, out, launch, VirtualAnswers(pid, seed),
                                vplan.participant(pid).profile())
    except KeyboardInterrupt:
        print("\ndry-run paused; run the same command to resume at the next unfinished trial")
        return 130
    report = out / "report"
    build_report(out, report)
    print(f"dry-run: {out}; report: {report / 'report.md'}, {report / 'report.html'}")
    return 0


def _report(args: argparse.Namespace) -> int:
    from app.tools.study.report import build_report

    out = args.out or args.folder / "report"
    _, summary = build_report(args.folder, out)
    print(f"report: {out / 'report.md'}, {out / 'report.html'} ({len(summary['conditions'])} conditions)")
    return 0


def _design(args: argparse.Namespace) -> int:
    d = design(load_plan(args.plan))
    for name, rnd in d["rounds"].items():
        print(f"round {name} ({rnd['label']}): {rnd['rows']}-row balanced Latin square over {rnd['order']}"
              + ("" if rnd["balanced"] else " (not fully counterbalanced with this many participants)"))
        for pid, entry in rnd["participants"].items():
            print(f"  {pid} (row {entry['row']}): " + " -> ".join(
                t["condition"] + ("*" if t["practice"] else "") for t in entry["trials"]))
    print("(* practice trial)")
    return 0


COMMANDS = {"run": _run, "dry-run": _dry_run, "report": _report, "design": _design}


def main(argv: list[str]) -> int:
    """Entry point of ``python main.py study``."""
    args = _parser().parse_args(argv)
    return COMMANDS[args.command](args)

"""``python main.py bench resolvers``: every resolver on every arm, kinematically (no physics), seeded.

Each arm drives a fixed suite of task-space trajectories, then ``--random`` random reachable twists.
A trajectory is a constant screw (a world-frame spatial twist): straight lines, rotations about the tool,
and the screw one joint alone would make, run past the singularity or limit that joint leads to (the
elbow stretching straight, shoulder and wrist axes aligning, joints driven past their limits). A random
twist is J(q0) dq for a random pose q0 and joint direction dq at 30 % of the speed limits, held 0.1 s.
Every tick the resolver, then the safety layer (app/control/safety.py, defaults), turns the command
dx = [v_ff + K (p_ref - p); w_ff + K log(R_ref R^T)] (K = 5 1/s) into qd, and q += qd dt (dt = 10 ms).
numpy's ``pinv(J) @ dx`` of the same Jacobian is timed in the same tick (alternately before and after
the resolver) for the solve-time ratio; times are the thread's CPU time, so other processes on a
busy machine do not inflate them.

Output: a Markdown table on stdout, ``--json FILE`` (one object per resolver x arm) and ``--plots DIR``
(joint speed and sigma_min along the singular trajectories, one PNG per arm and trajectory).
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin
import pybullet_data

from app.control.resolvers import RESOLVERS, Resolver, ResolverInput, ResolverResult, make_resolver
from app.control.safety import SafetyLayer
from app.core.config import ROOT
from app.core.errors import UnknownNameError
from app.robot.robot_model import RobotModel

DT_S = 0.01  # control period [s]
GAIN = 5.0  # task-space feedback [1/s]
ARMS: dict[str, tuple[Path, str, tuple[float, ...]]] = {  # urdf, tool link, ready pose [rad] / [m]
    "hmm_arm": (ROOT / "urdf" / "hmm_arm.urdf", "tool", (0.0, 0.2, 0.0, 0.7, 0.0, 0.2, 0.0)),
    "iiwa": (Path(pybullet_data.getDataPath()) / "kuka_iiwa" / "model.urdf", "lbr_iiwa_link_7",
             (0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0)),
    "hmm_arm_rail": (ROOT / "urdf" / "hmm_arm_rail.urdf", "tool", (0.0, 0.0, 0.2, 0.0, 0.7, 0.0, 0.2, 0.0)),
}


@dataclass(frozen=True)
class Trajectory:
    """A constant screw for ``duration_s`` [s] from the ready pose with ``start`` overrides (index -> value).

    ``kind`` "joint": the screw joint ``index`` makes at ``rate`` [rad/s]; "line": tool velocity ``vector``
    [m/s]; "rotate": angular velocity ``vector`` [rad/s] about the tool origin. ``singular`` marks the
    trajectories that are plotted.
    """

    name: str
    kind: str
    duration_s: float
    index: int = 0
    rate: float = 0.0
    vector: tuple[float, float, float] = (0.0, 0.0, 0.0)
    start: dict[int, float] = field(default_factory=dict)
    singular: bool = False


def _suite(arm: str) -> list[Trajectory]:
    common = [Trajectory("line-x", "line", 3.0, vector=(0.12, 0.0, 0.0)),
              Trajectory("line-z", "line", 3.0, vector=(0.0, 0.0, -0.12)),
              Trajectory("rotate-z", "rotate", 3.0, vector=(0.0, 0.0, 0.3))]
    if arm == "iiwa":
        return [
            *common,
            Trajectory("elbow-straight", "joint", 6.0, index=3, rate=0.3, start={3: -1.0}, singular=True),
            Trajectory("shoulder-align", "joint", 4.0, index=1, rate=-0.3, start={1: 0.6}, singular=True),
            Trajectory("wrist-align", "joint", 4.0, index=5, rate=-0.3, start={5: 0.6}, singular=True),
            Trajectory("limit-j1", "joint", 3.0, index=0, rate=0.4, start={0: 2.5})]
    k = 1 if arm == "hmm_arm_rail" else 0  # the rail shifts the arm's joint indices by one
    suite = [
        *common,
        Trajectory("elbow-stretch", "joint", 8.0, index=3 + k, rate=0.15, start={3 + k: 0.7}, singular=True),
        Trajectory("shoulder-align", "joint", 6.0, index=1 + k, rate=-0.2, start={1 + k: 0.6}, singular=True),
        Trajectory("wrist-pitch", "joint", 6.0, index=5 + k, rate=0.2, start={5 + k: 0.0}, singular=True),
        Trajectory("limit-yaw", "joint", 3.0, index=k, rate=0.2, start={k: 0.8})]
    if k:
        suite.append(Trajectory("limit-rail", "joint", 3.0, index=0, rate=0.1, start={0: 0.4}))
    return suite


@dataclass
class Tally:
    """Accumulators of one resolver on one arm (see docs/benchmarks.md for each metric)."""

    pos_err_m: list[float] = field(default_factory=list)
    rot_err_rad: list[float] = field(default_factory=list)
    qd_ratio: list[float] = field(default_factory=list)
    solve_ns: list[int] = field(default_factory=list)
    pinv_ns: list[int] = field(default_factory=list)
    violations: int = 0
    near_singular_ticks: int = 0
    along: float = 0.0  # sum of <achieved, feedforward> (angular rows weighted by 1 m)
    commanded: float = 0.0  # sum of |feedforward|^2

    def row(self, resolver: str, arm: str, redundant: int) -> dict[str, object]:
        pos, rot, ratio = (np.asarray(v) for v in (self.pos_err_m, self.rot_err_rad, self.qd_ratio))
        solve, ref = np.asarray(self.solve_ns) / 1e3, np.asarray(self.pinv_ns) / 1e3
        return {"resolver": resolver, "arm": arm, "redundant_joints": redundant,
                "pos_err_mm_mean": 1e3 * pos.mean(), "pos_err_mm_max": 1e3 * pos.max(),
                "rot_err_deg_mean": np.degrees(rot.mean()), "rot_err_deg_max": np.degrees(rot.max()),
                "qd_ratio_peak": ratio.max(), "qd_ratio_rms": float(np.sqrt(np.mean(ratio**2))),
                "limit_violations": self.violations, "near_singular_s": self.near_singular_ticks * DT_S,
                "speed_fraction": self.along / self.commanded, "solve_us_median": float(np.median(solve)),
                "solve_us_p99": float(np.percentile(solve, 99)),
                "solve_vs_pinv": float(np.median(solve) / np.median(ref))}


class _Timed(Resolver):
    """Times the wrapped resolver's ``solve`` [ns] (the only call the safety layer makes per tick)."""

    def __init__(self, inner: Resolver) -> None:
        self.inner, self.name, self.exact, self.elapsed_ns = inner, inner.name, inner.exact, 0

    def solve(self, problem: ResolverInput) -> ResolverResult:
        t0 = time.thread_time_ns()
        result = self.inner.solve(problem)
        self.elapsed_ns = time.thread_time_ns() - t0
        return result


def _screw(model: RobotModel, q0: np.ndarray, traj: Trajectory) -> np.ndarray:
    """World spatial twist [v_o; w] (6,): a point p of the tool moves at v_o + w x p."""
    p0 = model.fk(q0).position
    if traj.kind == "joint":
        column = model.jacobian(q0)[:, traj.index] * traj.rate
        return np.concatenate([column[:3] - np.cross(column[3:], p0), column[3:]])
    vector = np.asarray(traj.vector, dtype=float)
    if traj.kind == "line":
        return np.concatenate([vector, np.zeros(3)])
    return np.concatenate([-np.cross(vector, p0), vector])


def _run(model: RobotModel, resolver: _Timed, q0: np.ndarray, screw: np.ndarray, ticks: int,
         safety: SafetyLayer, tally: Tally, trace: list[tuple[float, float]] | None = None) -> None:
    """Track the reference pose exp(screw t) * pose(q0) for ``ticks`` control periods."""
    resolver.inner.reset()
    start = model.fk(q0)
    start_pose = pin.SE3(start.rotation, start.position)
    q = q0.copy()
    for k in range(ticks):
        ref = pin.exp6(screw * (k * DT_S)) * start_pose
        pose, jac = model.pose_and_jacobian(q)
        pos_err = ref.translation - pose.position
        rot_err = pin.log3(ref.rotation @ pose.rotation.T)
        feedforward = np.concatenate([screw[:3] + np.cross(screw[3:], ref.translation), screw[3:]])
        dx = feedforward + GAIN * np.concatenate([pos_err, rot_err])
        problem = ResolverInput(jac, dx, q, model.lower, model.upper, model.velocity_limit, DT_S)
        if k % 2:  # alternate which runs first, so cache effects do not favour either
            result, _ = safety.resolve(resolver, problem)
        t0 = time.thread_time_ns()
        np.linalg.pinv(jac) @ dx
        tally.pinv_ns.append(time.thread_time_ns() - t0)
        if not k % 2:
            result, _ = safety.resolve(resolver, problem)
        tally.solve_ns.append(resolver.elapsed_ns)
        ratio = float(np.max(np.abs(result.qd) / model.velocity_limit))
        tally.pos_err_m.append(float(np.linalg.norm(pos_err)))
        tally.rot_err_rad.append(float(np.linalg.norm(rot_err)))
        tally.qd_ratio.append(ratio)
        tally.near_singular_ticks += result.sigma_min < safety.sigma_slow
        tally.along += float((jac @ result.qd) @ feedforward)
        tally.commanded += float(feedforward @ feedforward)
        if trace is not None:
            trace.append((ratio, result.sigma_min))
        q = q + result.qd * DT_S
        tally.violations += bool(np.any(q < model.lower - 1e-9) or np.any(q > model.upper + 1e-9))


def bench_arm(arm: str, resolvers: list[str], random_twists: int, seed: int,
              time_scale: float = 1.0) -> tuple[list[dict], dict]:
    """Rows for every resolver on ``arm`` and the singular trajectories' traces {traj: {resolver: [...]}}."""
    urdf, link, ready = ARMS[arm]
    model = RobotModel(urdf, link)
    safety = SafetyLayer(model.lower, model.upper, model.velocity_limit)
    ready_q = np.array(ready)
    rng = np.random.default_rng(seed)
    randoms = []
    for _ in range(random_twists):
        q0 = model.random_q(rng, margin=0.2)
        step = rng.normal(size=model.n)
        step *= 0.3 / np.max(np.abs(step) / model.velocity_limit)
        column = model.jacobian(q0) @ step  # the tool twist of a joint motion that stays reachable
        p0 = model.fk(q0).position
        randoms.append((q0, np.concatenate([column[:3] - np.cross(column[3:], p0), column[3:]])))
    rows, traces = [], {}
    for name in resolvers:
        tally, resolver = Tally(), _Timed(make_resolver(name))
        for traj in _suite(arm):
            q0 = ready_q.copy()
            for index, value in traj.start.items():
                q0[index] = value
            trace = traces.setdefault(traj.name, {}).setdefault(name, []) if traj.singular else None
            ticks = max(1, round(time_scale * traj.duration_s / DT_S))
            _run(model, resolver, q0, _screw(model, q0, traj), ticks, safety, tally, trace)
        for q0, screw in randoms:
            _run(model, resolver, q0, screw, 10, safety, tally)
        rows.append(tally.row(name, arm, model.n - 6))
        print(f"  {arm:13s} {name:17s} done", flush=True)
    return rows, traces


COLUMNS = [("resolver", "{}"), ("arm", "{}"), ("redundant_joints", "{}"), ("pos_err_mm_mean", "{:.2f}"),
           ("pos_err_mm_max", "{:.1f}"), ("rot_err_deg_mean", "{:.3f}"), ("rot_err_deg_max", "{:.2f}"),
           ("qd_ratio_peak", "{:.2f}"), ("qd_ratio_rms", "{:.3f}"), ("limit_violations", "{}"),
           ("near_singular_s", "{:.2f}"), ("speed_fraction", "{:.3f}"), ("solve_us_median", "{:.1f}"),
           ("solve_us_p99", "{:.1f}"), ("solve_vs_pinv", "{:.2f}")]


def markdown(rows: list[dict]) -> str:
    """The rows as a Markdown table (one line per resolver x arm)."""
    lines = ["| " + " | ".join(c for c, _ in COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    lines += ["| " + " | ".join(fmt.format(row[c]) for c, fmt in COLUMNS) + " |" for row in rows]
    return "\n".join(lines)


def plot(traces: dict[str, dict[str, dict[str, list]]], directory: Path) -> list[Path]:
    """One PNG per arm and singular trajectory: max |qd_i| / limit_i and sigma_min against time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    directory.mkdir(parents=True, exist_ok=True)
    written = []
    for arm, by_traj in traces.items():
        for traj, by_resolver in by_traj.items():
            fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(9, 6))
            for i, (name, samples) in enumerate(by_resolver.items()):
                data = np.asarray(samples)
                t = np.arange(len(data)) * DT_S
                style = {"label": name, "lw": 1, "color": plt.cm.tab20(i % 20), "ls": "-" if "seed" in name else "--"}
                top.plot(t, data[:, 0], **style)
                bottom.plot(t, data[:, 1], **style)
            top.set_ylabel("max |qd| / limit")
            top.ticklabel_format(axis="y", useOffset=False)
            bottom.set_ylabel("sigma_min")
            bottom.set_xlabel("time [s]")
            bottom.set_yscale("log")
            top.set_title(f"{arm}: {traj}")
            top.legend(fontsize=7, ncol=3)
            path = directory / f"{arm}_{traj}.png"
            fig.tight_layout()
            fig.savefig(path, dpi=90)
            plt.close(fig)
            written.append(path)
    return written


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="main.py bench resolvers", description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="write one object per resolver x arm to this file")
    parser.add_argument("--plots", type=Path, help="write joint-speed / sigma_min PNGs to this directory")
    parser.add_argument("--resolvers", default=",".join(RESOLVERS.names()),
                        help="comma-separated --resolver names (default: all)")
    parser.add_argument("--arms", default=",".join(ARMS), help=f"comma-separated arms (default: {','.join(ARMS)})")
    parser.add_argument("--random", type=int, default=1000, help="random reachable twists per arm (default 1000)")
    parser.add_argument("--seed", type=int, default=0, help="RNG seed of the random twists (default 0)")
    parser.add_argument("--time-scale", type=float, default=1.0,
                        help="multiply every trajectory's duration (default 1; smaller for a smoke run)")
    args = parser.parse_args(argv)
    resolvers = [r.strip() for r in args.resolvers.split(",") if r.strip()]
    arms = [a.strip() for a in args.arms.split(",") if a.strip()]
    for name in resolvers:
        RESOLVERS.get(name)
    for arm in arms:
        if arm not in ARMS:
            raise UnknownNameError("arm", arm, ARMS)
    rows, traces = [], {}
    for arm in arms:
        arm_rows, traces[arm] = bench_arm(arm, resolvers, args.random, args.seed, args.time_scale)
        rows += arm_rows
    print(markdown(rows))
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=1, default=float) + "\n")
        print(f"wrote {args.json}")
    if args.plots is not None:
        print(f"wrote {len(plot(traces, args.plots))} plots to {args.plots}")
    return 0

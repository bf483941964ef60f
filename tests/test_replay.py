"""Input replay: a recorded session's command stream, replayed with the same settings, reproduces its joint
trajectory exactly; replayed with another resolver it drives that one, and the report compares both."""

from __future__ import annotations

import json

import numpy as np
import pytest

from app.core.command_log import default_log_path, read_log
from app.core.config import SessionConfig
from app.session.command_log import CommandLogHook
from app.session.hooks import SessionHook
from app.session.loop import Session
from app.tools.report import load_sessions, markdown_table
from drivers.replay import ReplayDriver

# The scripted pin_place session through the grasp of the pin at ~7 s (contacts and the grasp constraint must
# replay exactly too).
WORLD, SECONDS = "pin_place", 9.0


class Trajectory(SessionHook):
    """Keeps the measured joint angles [rad] of every tick."""

    def __init__(self) -> None:
        self.q: list[np.ndarray] = []

    def after_tick(self, ctx) -> None:
        self.q.append(ctx.observation.q.copy())


def _session(tmp_path, name: str, resolver: str = "seed", driver=None, poll_hz: float = 100.0,
             world: str = WORLD, seconds: float = SECONDS):
    rrd = tmp_path / f"{name}.rrd"
    traj = Trajectory()
    hooks = [CommandLogHook(default_log_path(rrd)), traj]
    cfg = SessionConfig(world=world, driver="replay" if driver else "scripted", resolver=resolver, actuators="ideal",
                        duration_s=seconds, poll_hz=poll_hz, record_path=rrd)
    with Session(cfg, driver=driver, hooks=hooks) as session:
        metrics = session.run()
    (tmp_path / f"{name}_metrics.json").write_text(json.dumps(metrics))
    return np.array(traj.q), metrics


@pytest.fixture(scope="module")
def original(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("replay")
    q, metrics = _session(tmp, "original")
    return tmp, q, metrics


def test_replay_with_the_same_settings_reproduces_the_joint_trajectory(original) -> None:
    tmp, q, metrics = original
    log = read_log(tmp / "original.rrd")  # the .rrd finds its command log next to it
    assert len(log.commands) == metrics["control_ticks"]
    q_replay, replayed = _session(tmp, "same", driver=ReplayDriver(log, 7))
    assert q_replay.shape == q.shape and q.shape[0] > 100
    assert np.array_equal(q_replay, q)  # bit for bit
    assert replayed["control_ticks"] == metrics["control_ticks"]  # it ends where the original did
    assert read_log(tmp / "same.rrd").commands == log.commands  # the replay's own log is the same stream


def test_replay_keeps_the_loops_staleness_rule_at_a_lower_poll_rate(tmp_path) -> None:
    q, _ = _session(tmp_path, "slow", poll_hz=20.0, world="empty", seconds=4.0)
    q_replay, _ = _session(tmp_path, "slow_replay", driver=ReplayDriver(read_log(tmp_path / "slow.rrd")),
                           poll_hz=20.0, world="empty", seconds=4.0)
    assert np.array_equal(q_replay, q)


def test_replay_drives_another_resolver_and_the_report_compares_both(original) -> None:
    tmp, q, metrics = original
    q_pinv, other = _session(tmp, "pinv", resolver="pinv", driver=ReplayDriver(read_log(tmp / "original.rrd")))
    assert other["end_reason"] in ("driver_finished", "success", "duration")  # it ran the replayed stream
    assert other["control_ticks"] <= metrics["control_ticks"]
    assert not np.array_equal(q_pinv, q[: len(q_pinv)])  # the same input, another redundancy resolution
    sessions = load_sessions([tmp / "original.rrd", tmp / "pinv.rrd"])
    assert [s.row["resolver"] for s in sessions] == ["seed", "pinv"]
    assert [s.row["driver"] for s in sessions] == ["scripted", "replay"]
    table = markdown_table(sessions)
    assert len(table.splitlines()) == 4 and "| original | scripted |" in table and "| pinv | replay |" in table

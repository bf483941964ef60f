"""Replay driver (``--driver replay --replay-from FILE``): feeds a recorded session's command stream back.

Each poll returns the command the original session consumed at the latest recorded tick at or before
the loop clock (once; later polls return None until the next tick's entry), with its original
timestamp, and the original driver's ``stale_after_s``: the loop applies the same staleness rule to the
same stamps, so replaying with the same settings reproduces the original joint trajectory exactly.
With another resolver, controller or actuator backend the same human input drives the new backend
(open loop: the recorded operator does not react to the new motion). The driver reports the recorded
health states and ``finished`` after the last entry, so the session ends where the original did.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from pathlib import Path

from app.core.command import Mode, OperatorCommand
from app.core.command_log import CommandLog, read_log
from app.core.errors import ConfigError
from app.core.observation import Observation
from app.core.settings import Settings, setting
from drivers.base import Driver, DriverContext, DriverPlugin, Health, HealthState

TIME_TOLERANCE_S = 1e-9  # [s] a tick matches a recorded entry this close to it


@dataclass(frozen=True)
class ReplayConfig(Settings):
    """Which recorded command stream to replay."""

    TITLE = "replay driver"
    replay_from: Path | None = setting(None, "--replay-from", "command log to replay: the .commands.jsonl a "
                                       "recorded session wrote, or its .rrd")


class ReplayDriver(Driver):
    """Plays a :class:`~app.core.command_log.CommandLog` back on the loop clock.

    Args:
        log: the recorded stream (``read_log(path)``).
        joints: the arm's chain joint count; joint-space commands must fit it.
    """

    name = "replay"

    def __init__(self, log: CommandLog, joints: int | None = None) -> None:
        if not log.commands:
            raise ConfigError("the command log holds no ticks; record a session of at least one tick")
        if joints is not None and joints != log.header.get("joints") and any(
                c.mode is not Mode.TWIST for c in log.commands):
            raise ConfigError(f"the log's joint commands are for {log.header.get('joints')} joints; this arm has "
                              f"{joints} (replay it with the original --urdf)")
        self.log = log
        self.stale_after_s = float(log.header["stale_after_s"])
        self._times = log.times.tolist()
        self._next = 0  # index of the next entry to hand out
        self._connected = False

    @property
    def finished(self) -> bool:
        """True once the last recorded tick has been handed out."""
        return self._next >= len(self._times)

    def connect(self) -> None:
        self._connected = True

    def disconnect(self) -> None:
        self._connected = False

    @property
    def health(self) -> Health:
        if not self._connected:
            return Health(HealthState.DISCONNECTED, "not connected")
        index = min(max(self._next - 1, 0), len(self._times) - 1)
        return Health(HealthState(self.log.health[index]), f"replaying tick {self._next}/{len(self._times)}")

    def poll(self, now_s: float, obs: Observation | None) -> OperatorCommand | None:
        if not self._connected:
            return None
        index = bisect.bisect_right(self._times, now_s + TIME_TOLERANCE_S) - 1
        if index < self._next:
            return None  # nothing recorded since the last entry handed out
        self._next = index + 1
        return self.log.commands[index]


HEADER_FLAGS = {"world": "--world", "loop_hz": "--loop-hz", "poll_hz": "--poll-hz"}  # header key -> session flag


def check_header(log: CommandLog, source: Path, session: dict[str, object], joints: int) -> None:
    """Refuse a replay whose session differs from the recorded one where the replay cannot be faithful: the
    world, the loop and poll rates (``session``: header key -> this session's value) and the arm's joint count.
    The one-line ConfigError names the flag to change; keys the header lacks (a hand-written log) pass."""
    header = log.header
    for key, flag in HEADER_FLAGS.items():
        recorded = header.get(key)
        if recorded is None or recorded == session.get(key):
            continue
        if isinstance(recorded, int | float) and isinstance(session.get(key), int | float) and math.isclose(
                recorded, session[key], rel_tol=1e-12):
            continue
        was, now = (f"{v:g}" if isinstance(v, int | float) else str(v) for v in (recorded, session.get(key)))
        raise ConfigError(f"--replay-from {source} was recorded with {flag} {was}, this session runs {flag} {now}; "
                          f"pass {flag} {was} to replay it")
    recorded_joints = header.get("joints")
    if recorded_joints is not None and recorded_joints != joints:
        raise ConfigError(f"--replay-from {source} was recorded on an arm of {recorded_joints} joints, this --urdf "
                          f"has {joints}; pass the original --urdf (and --tool-link) to replay it")


def _create(ctx: DriverContext) -> ReplayDriver:
    path = ctx.config.replay_from
    if path is None:
        raise ConfigError("--driver replay needs --replay-from FILE (a .commands.jsonl, or the .rrd it sits next to)")
    return ReplayDriver(read_log(Path(path)), len(ctx.joint_names))


PLUGIN = DriverPlugin(name="replay", summary="replays a recorded session's operator commands",
                      create=_create, config_class=ReplayConfig)

"""The serving session's hook: after every tick it publishes the state, the events (the loop's and the remote
driver's control events, which it also logs in the recording) and each camera frame the operator would now be
shown, on the remote driver's link. The driver itself publishes the feedback (``send_feedback``).

A frame's capture time on the server clock is the clock now minus its age in loop time (the serving session is
paced to the wall clock), so a station measures the video age end to end.
"""

from __future__ import annotations

import math

from app.core.remote.info import SessionDescription
from app.core.remote.messages import END_EVENT, EventMessage, FrameMessage
from app.core.remote.state import HEALTH, StateMessage
from app.operator.cameras.hook import CameraHook
from app.session.context import SessionInfo, TickContext
from app.session.hooks import SessionHook
from drivers.remote.driver import RemoteDriver


class ServeHook(SessionHook):
    """Publishes each tick for the stations (see module docstring).

    Args:
        driver: the session's remote driver (its link carries everything).
        cameras: the session's camera hook (None: no camera streams).
    """

    def __init__(self, driver: RemoteDriver, cameras: CameraHook | None = None) -> None:
        self.driver, self.cameras = driver, cameras
        self.states = 0
        self.events = 0
        self.frames: dict[str, int] = {}
        self.control_events: list[dict[str, object]] = []  # the remote driver's, for the metrics
        self._shown: dict[str, float] = {}
        self._time_s = 0.0  # camera -> capture time [s] of the frame published last

    def on_start(self, info: SessionInfo) -> None:
        names = self.cameras.settings.names if self.cameras is not None else ()
        self.driver.describe(SessionDescription(
            info.world_name, info.cfg.loop_hz, info.stale_after_s, info.joint_names, tuple(info.lower.tolist()),
            tuple(info.upper.tolist()), tuple(info.home.tolist()), tuple(names), info.plan))

    def after_tick(self, ctx: TickContext) -> None:
        d, self._time_s = self.driver, ctx.time_s
        for kind, text, level in d.drain_notes():
            ctx.sink.event(ctx.time_s, kind, text, level)
            self.control_events.append({"time_s": round(ctx.time_s, 6), "kind": kind, "text": text})
            d.publish("event", EventMessage(ctx.time_s, kind, text, level).encode())
            self.events += 1
        for event in ctx.events:
            d.publish("event", EventMessage(event.time_s, event.kind, event.text, event.level).encode())
            self.events += 1
        now = d.clock()
        obs, cmd, c = ctx.observation, ctx.command, d.control
        health = ctx.health.state.value if ctx.health.state.value in HEALTH else "fault"
        state = StateMessage(
            ctx.tick, ctx.time_s, now, c.holder, health, ctx.health.message, estop=c.estopped, armed=c.armed,
            enable=cmd.enable, in_contact=obs.in_contact, success=ctx.task.success, finished=d.finished,
            echo_seq=d.echo_seq, command_age_s=ctx.latency_s if math.isfinite(ctx.latency_s) else math.nan,
            mode=cmd.mode.value, frame=cmd.frame.value, gripper=cmd.gripper.value, speed_scale=cmd.speed_scale,
            limiter=ctx.safety.limiter, severity=float(ctx.safety.severity), gripper_opening_m=obs.gripper_opening_m,
            q=tuple(obs.q.tolist()), qd=tuple(obs.qd.tolist()), tool_position=tuple(obs.tool_position.tolist()),
            tool_rotation=tuple(obs.tool_rotation.ravel().tolist()), phase=ctx.task.phase,
            progress=float(ctx.task.progress))
        d.publish("state", state.encode())
        self.states += 1
        if self.cameras is not None:
            for name, (jpeg, t) in self.cameras.latest.items():
                if self._shown.get(name) != t:
                    self._shown[name] = t
                    d.publish_frame(name, FrameMessage(t, now - (ctx.time_s - t), jpeg).encode())
                    self.frames[name] = self.frames.get(name, 0) + 1

    def on_close(self) -> None:
        self.driver.publish("event", EventMessage(self._time_s, END_EVENT, "the served session ended").encode())

    def metrics(self) -> dict[str, object]:
        return {"remote": {"states_published": self.states, "events_published": self.events,
                           "frames_published": dict(self.frames), "holder_at_end": self.driver.control.holder,
                           "control_events": self.control_events[-200:]}}

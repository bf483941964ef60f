"""The hook that writes a session's consumed command stream; the file format is :mod:`app.core.command_log`."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from app.core.command_log import FORMAT, VERSION, command_to_dict
from app.session.context import SessionInfo, TickContext
from app.session.hooks import SessionHook
from app.session.output_guard import describe


class CommandLogHook(SessionHook):
    """Writes the consumed command stream of a session to ``path`` (see module docstring)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.ticks = 0
        self._fd: int | None = None

    def on_start(self, info: SessionInfo) -> None:
        cfg = info.cfg
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        except OSError as exc:
            raise describe(exc, "--commands-out", self.path) from None
        self._health = ""
        header = {"format": FORMAT, "version": VERSION, "loop_hz": cfg.loop_hz, "poll_hz": cfg.poll_hz,
                  "stale_after_s": info.stale_after_s, "driver": cfg.driver, "world": cfg.world,
                  "resolver": cfg.resolver, "actuators": cfg.actuators, "controller": cfg.controller,
                  "seed": cfg.seed, "joints": len(info.joint_names)}
        self._write(header)

    def _write(self, data: dict[str, Any]) -> None:
        """One line with one ``os.write``; a failed write (a full disk) is an OutputError naming the log."""
        try:
            os.write(self._fd, (json.dumps(data, separators=(",", ":")) + "\n").encode())
        except OSError as exc:
            raise describe(exc, "--commands-out", self.path) from None

    def after_tick(self, ctx: TickContext) -> None:
        line: dict[str, Any] = {"t": ctx.time_s - ctx.dt_s, "c": command_to_dict(ctx.command)}
        health = ctx.health.state.value
        if health != self._health:
            line["h"] = self._health = health
        self._write(line)
        self.ticks += 1

    def metrics(self) -> dict[str, object]:
        return {"commands_log": str(self.path)}

    def on_close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

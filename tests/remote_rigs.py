"""Real Zenoh stations on loopback for the remote tests: free endpoints, a streaming station in a thread, and
helpers that start ``serve`` and ``station`` as processes. Nothing of Zenoh is mocked."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

from app.core.command import OperatorCommand
from app.core.remote.keys import KeySpace
from app.remote.link import StationLink
from drivers.remote.link import LinkSettings

ROOT = Path(__file__).resolve().parent.parent
ENV = {**os.environ, "SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy", "RERUN_ANALYTICS": "0",
       "PYTHONUNBUFFERED": "1"}


def free_endpoint() -> str:
    """A TCP endpoint on 127.0.0.1 whose port was free a moment ago."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def session_id() -> str:
    return f"t{uuid.uuid4().hex[:10]}"


class StreamingStation:
    """A station in a thread of this process: claims control, sends ``released`` released commands, then holds
    the dead-man with ``twist`` at ``rate_hz`` until stopped. Commands are stamped on this machine's monotonic
    clock, which is the server's clock when the server runs in this process too."""

    def __init__(self, session: str, endpoint: str, name: str = "rig", twist: tuple[float, ...] = (0.5, 0, 0, 0, 0, 0),
                 released: int = 3, rate_hz: float = 100.0) -> None:
        self.keys, self.endpoint, self.name = KeySpace(session), endpoint, name
        self.twist, self.released, self.period_s = twist, released, 1.0 / rate_hz
        self.link: StationLink | None = None
        self._thread: threading.Thread | None = None
        self._run = False
        self.seq = 0

    def open(self) -> None:
        self.close()
        self.link = StationLink(self.keys, LinkSettings(connect=(self.endpoint,)), self.name)
        self.link.open()

    def _stream(self) -> None:
        self.link.control(True)
        sent = 0
        while self._run:
            self.seq += 1
            enable = sent >= self.released
            self.link.send_command(self.seq, OperatorCommand(timestamp_s=time.monotonic(), enable=enable,
                                                             twist=self.twist if enable else (0.0,) * 6))
            sent += 1
            time.sleep(self.period_s)

    def start(self) -> None:
        self.stop()
        self._run = True
        self._thread = threading.Thread(target=self._stream, daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._run = False
        if self._thread is not None:
            self._thread.join(timeout=5)
            self._thread = None

    def close(self) -> None:
        self.stop()
        if self.link is not None:
            self.link.close()
            self.link = None


def main_py(*args: str, stdin: int | None = None) -> subprocess.Popen:
    """``python main.py ARGS`` as a process with text pipes (headless SDL, unbuffered output)."""
    return subprocess.Popen([sys.executable, "main.py", *args], cwd=ROOT, env=ENV, stdin=stdin, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)

"""Key expressions of one remote session: everything lives under ``hmm/<session id>/`` (see docs/remote.md).

================================  =======================  =================================================
key                               direction, kind          what
================================  =======================  =================================================
``hmm/<sid>/server``              liveliness token         the simulator is up
``hmm/<sid>/station/<station>``   liveliness token         a station is up (lost token: the station is gone)
``hmm/<sid>/info``                queryable (server)       the session description, JSON
``hmm/<sid>/clock``               queryable (server)       clock-offset exchange
``hmm/<sid>/control``             queryable (server)       claim or release control
``hmm/<sid>/command/<station>``   put, station -> server   operator commands
``hmm/<sid>/estop/<station>``     put, station -> server   e-stop and e-stop reset
``hmm/<sid>/state``               put, server -> stations  the arm and the loop, every control tick
``hmm/<sid>/feedback``            put, server -> stations  the loop's Feedback, every control tick
``hmm/<sid>/event``               put, server -> stations  session events
``hmm/<sid>/camera/<camera>``     put, server -> stations  JPEG camera frames
================================  =======================  =================================================
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from app.core.errors import ConfigError

ROOT = "hmm"
_NAME = re.compile(r"[A-Za-z0-9_\-]{1,64}")


def check_name(what: str, name: str) -> str:
    """``name`` if it is a valid single key chunk (1..64 of A-Z a-z 0-9 _ -), else ConfigError."""
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise ConfigError(f"{what} {name!r}: use 1 to 64 letters, digits, '_' or '-' (it is a Zenoh key chunk)")
    return name


@dataclass(frozen=True)
class KeySpace:
    """The key expressions of session ``session_id`` (default ``default``)."""

    session_id: str = "default"

    def __post_init__(self) -> None:
        check_name("remote session id", self.session_id)

    @property
    def prefix(self) -> str:
        return f"{ROOT}/{self.session_id}"

    @property
    def server(self) -> str:
        return f"{self.prefix}/server"

    def station(self, station: str = "*") -> str:
        return f"{self.prefix}/station/{station}"

    @property
    def info(self) -> str:
        return f"{self.prefix}/info"

    @property
    def clock(self) -> str:
        return f"{self.prefix}/clock"

    @property
    def control(self) -> str:
        return f"{self.prefix}/control"

    def command(self, station: str = "*") -> str:
        return f"{self.prefix}/command/{station}"

    def estop(self, station: str = "*") -> str:
        return f"{self.prefix}/estop/{station}"

    @property
    def state(self) -> str:
        return f"{self.prefix}/state"

    @property
    def feedback(self) -> str:
        return f"{self.prefix}/feedback"

    @property
    def event(self) -> str:
        return f"{self.prefix}/event"

    def camera(self, camera: str = "*") -> str:
        return f"{self.prefix}/camera/{camera}"

    def last_chunk(self, key: str) -> str:
        """The station or camera name a wildcard key ended in (ProtocolError-free: '' when malformed)."""
        name = str(key).rpartition("/")[2]
        return name if _NAME.fullmatch(name) else ""

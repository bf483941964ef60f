"""Settings of the remote driver (``--remote-*``), shared by ``serve`` and ``station`` for the link."""

from __future__ import annotations

from dataclasses import dataclass

from app.core.remote.keys import check_name
from app.core.settings import Settings, setting
from drivers.remote.link import LinkSettings, check_endpoint

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"


def endpoints(text: str) -> tuple[str, ...]:
    """Comma-separated Zenoh endpoints -> a tuple (each checked; "" is none)."""
    return tuple(check_endpoint(e.strip()) for e in text.split(",") if e.strip())


@dataclass(frozen=True)
class RemoteConfig(Settings):
    """The server's side of a remote session: key space, endpoints, command watchdog and link lease."""

    TITLE = "remote driver"
    session_id: str = setting("default", "--remote-session", "session id: every key lives under hmm/ID/ (1-64 "
                              "letters, digits, _ or -)", metavar="ID")
    listen: str = setting(DEFAULT_ENDPOINT, "--remote-listen", "Zenoh endpoints to listen on, comma-separated "
                          "(tcp/0.0.0.0:7447 for every interface; '' for none, with --remote-connect)",
                          metavar="ENDPOINTS")
    connect: str = setting("", "--remote-connect", "Zenoh endpoints to connect to, comma-separated (a zenohd "
                           "router, or a peer)", metavar="ENDPOINTS")
    watchdog_s: float = setting(0.1, "--remote-watchdog", "no motion when the controlling station's newest "
                                "command is older than this (end to end)", unit="s", ge=0.01, le=1.0)
    lease_s: float = setting(3.0, "--remote-lease", "a station whose link goes silent is lost after this long",
                             unit="s", ge=0.1, le=60)

    def __post_init__(self) -> None:
        super().__post_init__()
        check_name("--remote-session", self.session_id)
        self.link  # noqa: B018 - validates the endpoints and the lease

    @property
    def link(self) -> LinkSettings:
        """The Zenoh link these settings describe."""
        return LinkSettings(endpoints(self.listen), endpoints(self.connect), self.lease_s)

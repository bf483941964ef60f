"""Settings of the phone driver (``--phone-*``)."""

from __future__ import annotations

from dataclasses import dataclass

from app.core.errors import ConfigError
from app.core.settings import Settings, setting
from drivers.phone.mapping import DIRECTIONS


@dataclass(frozen=True)
class PhoneConfig(Settings):
    """UDP endpoint, pairing key, arrow mapping and watchdog of the phone driver."""

    TITLE = "phone driver"
    bind: str = setting("0.0.0.0", "--phone-bind", "address to listen on for phone packets (default 0.0.0.0: every "
                        "interface, so the first sender on the network pairs unless --phone-pair-key is set; "
                        "127.0.0.1: this machine only)", aliases=("--udp-bind",), metavar="ADDR")
    port: int = setting(5555, "--phone-port", "UDP port for phone packets (0: any free port)", ge=0, le=65535,
                        aliases=("--udp-port",))
    pair_key: str | None = setting(None, "--phone-pair-key", "shared secret: accept only packets signed with "
                                   "HMAC-SHA256(KEY) and a rising seq", aliases=("--pair-key",), metavar="KEY")
    mapping: str = setting("unit", "--phone-mapping", "arrow direction: unit (a unit vector along the device) or "
                           "seed (the seed's formulas)", choices=tuple(sorted(DIRECTIONS)))
    orientation_gain: float = setting(2.0, "--phone-orientation-gain", "angular command per radian of phone "
                                      "rotation with Orientation held", unit="1/rad", gt=0, le=100)
    watchdog_s: float = setting(0.25, "--phone-watchdog", "no motion after this long without a valid reading",
                                unit="s", gt=0, le=2)
    status_hz: float = setting(10.0, "--phone-status-hz", "status datagrams back to a paired phone (project "
                               "packets) per second; a change goes at once", unit="Hz", gt=0, le=50)
    vibrate_limit_ms: int = setting(200, "--phone-vibrate-limit", "the phone vibrates this long when a safety "
                                    "limiter starts acting (0: never)", unit="ms", ge=0, le=5000)
    vibrate_contact_ms: int = setting(120, "--phone-vibrate-contact", "the phone vibrates this long when the arm "
                                      "starts touching something (0: never)", unit="ms", ge=0, le=5000)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.pair_key is not None and len(self.pair_key.encode("utf-8")) < 8:
            raise ConfigError("--phone-pair-key must be at least 8 bytes; use a long random string")

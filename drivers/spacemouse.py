"""``--driver spacemouse``: a 3Dconnexion SpaceMouse (6-D mouse) read through hidapi.

HID input reports (little-endian signed 16-bit counts after the report id byte):

* report 1: translation x, y, z (7 bytes); newer models (SpaceMouse Wireless, Pro Wireless, Compact,
  Universal Receiver) send all six axes in report 1 (13 bytes: x, y, z, rx, ry, rz) and no report 2;
* report 2: rotation rx, ry, rz (7 bytes);
* report 3: buttons, a little-endian bit mask (bit 0 left, bit 1 right).

The device's axes are x right, y toward the user, z down, rotations right-handed about them; the task
axes are x right, y forward, z up, so the default per-axis signs are ``1,-1,-1,1,-1,-1``
(``--spacemouse-signs`` to change them). Counts are scaled by ``full_scale`` to [-1, 1], then a deadband
removes rest drift. Hold the left button as the dead-man; the right button toggles the gripper.
The device only reports while the cap moves (or is held off centre), so a deflection with no report for
``stale_after_s`` is stale and yields no motion. ``hid`` is imported in ``connect()``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

from app.core.command import Frame, Gripper, OperatorCommand
from app.core.errors import ConfigError, DriverError
from app.core.observation import Observation
from app.core.settings import Settings, setting
from drivers.base import Driver, DriverContext, DriverPlugin, Health, HealthState

VENDOR_LOGITECH, VENDOR_3DCONNEXION = 0x046D, 0x256F  # 3Dconnexion devices use both USB vendor ids
PRODUCTS: dict[tuple[int, int], str] = {
    (VENDOR_LOGITECH, 0xC603): "SpaceMouse Plus XT", (VENDOR_LOGITECH, 0xC606): "SpaceMouse Classic",
    (VENDOR_LOGITECH, 0xC621): "SpaceBall 5000", (VENDOR_LOGITECH, 0xC623): "SpaceTraveler",
    (VENDOR_LOGITECH, 0xC625): "SpacePilot", (VENDOR_LOGITECH, 0xC626): "SpaceNavigator",
    (VENDOR_LOGITECH, 0xC627): "SpaceExplorer", (VENDOR_LOGITECH, 0xC628): "SpaceNavigator for Notebooks",
    (VENDOR_LOGITECH, 0xC629): "SpacePilot Pro", (VENDOR_LOGITECH, 0xC62B): "SpaceMouse Pro",
    (VENDOR_3DCONNEXION, 0xC62E): "SpaceMouse Wireless", (VENDOR_3DCONNEXION, 0xC62F): "SpaceMouse Wireless",
    (VENDOR_3DCONNEXION, 0xC631): "SpaceMouse Pro Wireless", (VENDOR_3DCONNEXION, 0xC632): "SpaceMouse Pro Wireless",
    (VENDOR_3DCONNEXION, 0xC633): "SpaceMouse Enterprise", (VENDOR_3DCONNEXION, 0xC635): "SpaceMouse Compact",
    (VENDOR_3DCONNEXION, 0xC652): "3Dconnexion Universal Receiver",
}
AXIS_NAMES = ("x", "y", "z", "rx", "ry", "rz")  # device axis order, also the task axis order
DEFAULT_SIGNS = (1.0, -1.0, -1.0, 1.0, -1.0, -1.0)
REPORT_BYTES = 64  # longest report read at once [bytes]
MAX_REPORTS_PER_POLL = 64  # bound on the reports drained in one poll (keeps poll non-blocking)


class HidDevice(Protocol):
    """The part of ``hid.device`` the driver uses (the transport boundary)."""

    def read(self, max_length: int) -> list[int]: ...
    def close(self) -> None: ...


@dataclass(frozen=True)
class RawState:
    """The device state as reported: six axes in counts, shape (6,), and the button bit mask."""

    counts: tuple[int, ...] = (0,) * 6
    buttons: int = 0


def _int16s(data: Sequence[int]) -> tuple[int, ...]:
    return tuple(int.from_bytes(bytes(data[i:i + 2]), "little", signed=True) for i in range(0, len(data) - 1, 2))


def parse_report(report: Sequence[int], state: RawState) -> RawState:
    """Apply one HID input report (id byte first) to ``state``; unknown reports leave it unchanged."""
    rid, body = (report[0], report[1:]) if report else (0, ())
    if rid == 1 and len(body) >= 12:
        return RawState(_int16s(body[:12]), state.buttons)
    if rid == 1 and len(body) >= 6:
        return RawState(_int16s(body[:6]) + state.counts[3:], state.buttons)
    if rid == 2 and len(body) >= 6:
        return RawState(state.counts[:3] + _int16s(body[:6]), state.buttons)
    if rid == 3 and body:
        return RawState(state.counts, int.from_bytes(bytes(body), "little"))
    return state


@dataclass(frozen=True)
class SpaceMouseConfig(Settings):
    """Scaling and bindings.

    Attributes:
        signs: per task axis (x y z rx ry rz) sign applied to the device axis, each 1 or -1.
        full_scale: device counts [count] that mean full deflection (1.0).
        deadband: normalised deflection below which an axis reads zero.
        speed_scale: speed scale in (0, 1] sent with every command.
        frame: frame of the twist.
        deadman_bit, gripper_bit: button bits of the dead-man (held) and the gripper toggle.
    """

    TITLE = "spacemouse driver"
    signs: tuple[float, ...] = setting(DEFAULT_SIGNS, "--spacemouse-signs", "per-axis signs (1 or -1) from the "
                                       "device axes to the task axes x,y,z,rx,ry,rz (default 1,-1,-1,1,-1,-1: push "
                                       "away = forward, lift = up)", metavar="SX,SY,SZ,SRX,SRY,SRZ")
    full_scale: float = setting(350.0, "--spacemouse-full-scale", "device counts meaning full deflection",
                                unit="counts", gt=0, le=32768, metavar="COUNTS")
    deadband: float = setting(0.05, "--spacemouse-deadband", "normalised deflection read as zero", ge=0, lt=1,
                              metavar="FRACTION")
    speed_scale: float = setting(0.5, "--spacemouse-speed", "speed scale in (0, 1] times --max-linear / "
                                 "--max-angular", gt=0, le=1, metavar="SCALE")
    frame: Frame = setting(Frame.BASE, "--spacemouse-frame", "frame of the twist",
                           choices=tuple(f.value for f in Frame))
    deadman_bit: int = setting(0, help="button bit of the dead-man", ge=0, le=63)
    gripper_bit: int = setting(1, help="button bit of the gripper toggle", ge=0, le=63)

    def __post_init__(self) -> None:
        super().__post_init__()
        if len(self.signs) != 6 or any(s not in (1.0, -1.0) for s in self.signs):
            raise ConfigError(f"--spacemouse-signs must be six values of 1 or -1 (x,y,z,rx,ry,rz), got {self.signs}")
        if self.deadman_bit == self.gripper_bit:
            raise ConfigError("spacemouse dead-man and gripper must be two different button bits")

    def twist(self, counts: Sequence[int]) -> tuple[float, ...]:
        """Normalised task twist, shape (6,), in [-1, 1] from device counts, shape (6,)."""
        out = []
        for sign, c in zip(self.signs, counts, strict=True):
            v = max(-1.0, min(1.0, c / self.full_scale))
            mag = 0.0 if abs(v) < self.deadband else (abs(v) - self.deadband) / (1.0 - self.deadband)
            out.append(sign * (mag if v >= 0 else -mag) + 0.0)
        return tuple(out)


def open_first_spacemouse() -> tuple[HidDevice, str]:
    """Open the first 3Dconnexion device hidapi sees (non-blocking); DriverError says what to check."""
    try:
        import hid
    except ImportError as exc:
        raise DriverError(f"the spacemouse driver needs hidapi (pip install -r requirements.txt): {exc}") from exc
    found = [d for d in hid.enumerate() if (d["vendor_id"], d["product_id"]) in PRODUCTS]
    if not found:
        raise DriverError("no 3Dconnexion SpaceMouse found (USB vendor 046d or 256f); plug it in and check that "
                          "your user may open it (Linux: a udev rule for the USB device, see "
                          "docs/drivers/spacemouse.md), or pick another --driver")
    info = found[0]
    name = PRODUCTS[(info["vendor_id"], info["product_id"])]
    device = hid.device()
    try:
        device.open_path(info["path"])
        device.set_nonblocking(1)
    except OSError as exc:
        raise DriverError(f"found a {name} but could not open it ({exc}); on Linux add a udev rule giving your "
                          "user access to the USB device (see docs/drivers/spacemouse.md), or stop programs holding it "
                          "(spacenavd, 3DxWare)") from exc
    return device, name


class SpaceMouseDriver(Driver):
    """6-D mouse jogging: the cap's push and twist are the task twist, the left button the dead-man."""

    name = "spacemouse"
    live = True  # a person in real time: the loop is paced to the wall clock

    def __init__(self, config: SpaceMouseConfig | None = None,
                 opener: Callable[[], tuple[HidDevice, str]] = open_first_spacemouse) -> None:
        self.config = config or SpaceMouseConfig()
        self._opener = opener
        self._device: HidDevice | None = None
        self._reset()

    def _reset(self) -> None:
        self.state = RawState()
        self.gripper = Gripper.HOLD
        self.product = ""
        self.fault = ""
        self._last_motion_s: float | None = None  # loop time [s] of the newest axis report
        self._stale = False

    def connect(self) -> None:
        self._reset()
        self._device, self.product = self._opener()

    def disconnect(self) -> None:
        if self._device is not None:
            self._device.close()
            self._device = None

    @property
    def health(self) -> Health:
        if self.fault:
            return Health(HealthState.FAULT, self.fault)
        if self._device is None:
            return Health(HealthState.DISCONNECTED, "not connected")
        if self._stale:
            return Health(HealthState.STALE, "the cap is off centre but the device stopped reporting")
        return Health(HealthState.OK, f"{self.product}, frame {self.config.frame.value}")

    def raw_state(self) -> dict[str, float]:
        """Axes in counts and buttons as read, for recording under ``/input/spacemouse/*``."""
        return {**dict(zip(AXIS_NAMES, map(float, self.state.counts), strict=True)),
                "buttons": float(self.state.buttons)}

    def poll(self, now_s: float, obs: Observation | None) -> OperatorCommand | None:
        if self._device is None:
            return None
        before = self.state
        try:
            for _ in range(MAX_REPORTS_PER_POLL):
                report = self._device.read(REPORT_BYTES)
                if not report:
                    break
                self.state = parse_report(report, self.state)
                if report[0] in (1, 2):
                    self._last_motion_s = now_s
        except OSError as exc:
            self.fault = f"{self.product} stopped responding ({exc}); reconnect it and restart the session"
            self._device.close()
            self._device = None
            return OperatorCommand(timestamp_s=now_s, enable=False, gripper=self.gripper, source=self.name)
        cfg = self.config
        if self.state.buttons >> cfg.gripper_bit & 1 and not before.buttons >> cfg.gripper_bit & 1:
            self.gripper = Gripper.OPEN if self.gripper is Gripper.CLOSE else Gripper.CLOSE
        twist = cfg.twist(self.state.counts)
        last = self._last_motion_s
        self._stale = any(twist) and (last is None or now_s - last > self.stale_after_s)
        enable = bool(self.state.buttons >> cfg.deadman_bit & 1) and not self._stale
        return OperatorCommand(timestamp_s=now_s, enable=enable, twist=twist if enable else (0.0,) * 6,
                               frame=cfg.frame, gripper=self.gripper, speed_scale=cfg.speed_scale, source=self.name)


def _create(ctx: DriverContext) -> SpaceMouseDriver:
    return SpaceMouseDriver(ctx.config)


PLUGIN = DriverPlugin(name="spacemouse", summary="3Dconnexion SpaceMouse through hidapi (left button: dead-man)",
                      create=_create, config_class=SpaceMouseConfig)

"""SpaceMouse driver: HID report parsing on recorded byte strings, signs, buttons, staleness, and no device.

The transport boundary is the ``hid.device`` object: tests replay recorded reports through a stand-in with
the same ``read`` / ``close`` calls; everything above it is the real driver.
"""

from __future__ import annotations

import numpy as np
import pytest

from app.core.command import Frame, Gripper
from app.core.errors import ConfigError, DriverError
from drivers.base import DriverContext, HealthState
from drivers.spacemouse import PLUGIN, PRODUCTS, RawState, SpaceMouseConfig, SpaceMouseDriver, parse_report

# Recorded reports (report id first). SpaceNavigator (046d:c626): translation and rotation in reports 1 and 2.
NAV_TRANSLATION = bytes.fromhex("015e01a2fe0000")  # x +350, y -350, z 0
NAV_ROTATION = bytes.fromhex("020000e2ff0a00")  # rx 0, ry -30, rz +10
# SpaceMouse Wireless (256f:c62e): all six axes in one 13-byte report 1.
WIRELESS_SIX = bytes.fromhex("01640000009cff2c01f6ff0500")  # x 100, y 0, z -100, rx 300, ry -10, rz 5
BUTTON_LEFT, BUTTON_RIGHT, BUTTON_BOTH, BUTTON_NONE = (bytes.fromhex(h) for h in ("030100", "030200", "030300",
                                                                                     "030000"))
BATTERY = bytes.fromhex("1764")  # a wireless battery report: not input, ignored


class ReplayHid:
    """Stands in for an opened, non-blocking ``hid.device``: returns queued reports, then nothing."""

    def __init__(self) -> None:
        self.queue: list[bytes] = []
        self.closed = 0
        self.error: OSError | None = None

    def read(self, max_length: int) -> list[int]:
        if self.error is not None:
            raise self.error
        return list(self.queue.pop(0)[:max_length]) if self.queue else []

    def close(self) -> None:
        self.closed += 1


def connected(config: SpaceMouseConfig | None = None) -> tuple[SpaceMouseDriver, ReplayHid]:
    hid = ReplayHid()
    driver = SpaceMouseDriver(config, opener=lambda: (hid, "SpaceNavigator"))
    driver.connect()
    return driver, hid


def report1(*counts: int) -> bytes:
    return bytes([1]) + b"".join(int(c).to_bytes(2, "little", signed=True) for c in counts)


def test_parse_translation_and_rotation_reports() -> None:
    state = parse_report(NAV_TRANSLATION, RawState())
    assert state.counts == (350, -350, 0, 0, 0, 0)
    state = parse_report(NAV_ROTATION, state)
    assert state.counts == (350, -350, 0, 0, -30, 10)


def test_parse_six_axis_report_of_newer_models() -> None:
    assert parse_report(WIRELESS_SIX, RawState(buttons=1)) == RawState((100, 0, -100, 300, -10, 5), 1)


def test_parse_buttons_and_ignore_other_reports() -> None:
    assert [parse_report(r, RawState()).buttons for r in (BUTTON_LEFT, BUTTON_RIGHT, BUTTON_BOTH)] == [1, 2, 3]
    state = RawState((1, 2, 3, 4, 5, 6), 1)
    assert parse_report(BATTERY, state) == state


def test_full_scale_deadband_and_default_signs() -> None:
    cfg = SpaceMouseConfig()
    assert cfg.twist((350, 350, 350, 350, 350, 350)) == (1.0, -1.0, -1.0, 1.0, -1.0, -1.0)
    assert cfg.twist((10, -15, 0, 0, 0, 0)) == (0.0,) * 6  # 10 / 350 = 0.03 < deadband 0.05
    assert cfg.twist((175, 0, 0, 0, 0, 0))[0] == pytest.approx((0.5 - 0.05) / 0.95)
    assert cfg.twist((1000, 0, 0, 0, 0, 0))[0] == 1.0  # clipped


def test_left_button_is_the_deadman_and_push_away_is_forward() -> None:
    driver, hid = connected()
    hid.queue += [report1(0, -350, 0), NAV_ROTATION[:1] + bytes(6)]
    cmd = driver.poll(0.0, None)
    assert not cmd.enable and cmd.twist == (0.0,) * 6
    hid.queue += [BUTTON_LEFT, report1(0, -350, 0)]
    cmd = driver.poll(0.01, None)
    assert cmd.enable and cmd.twist == pytest.approx((0.0, 1.0, 0.0, 0.0, 0.0, 0.0)) and cmd.timestamp_s == 0.01
    assert driver.raw_state() == {"x": 0.0, "y": -350.0, "z": 0.0, "rx": 0.0, "ry": 0.0, "rz": 0.0, "buttons": 1.0}


def test_signs_come_from_config() -> None:
    driver, hid = connected(SpaceMouseConfig(signs=(1.0,) * 6, frame=Frame.TOOL))
    hid.queue += [BUTTON_LEFT, WIRELESS_SIX]
    cmd = driver.poll(0.0, None)
    assert cmd.frame is Frame.TOOL
    assert np.sign(cmd.twist).tolist() == [1.0, 0.0, -1.0, 1.0, 0.0, 0.0]  # ry, rz inside the deadband


def test_right_button_toggles_the_gripper_once_per_press() -> None:
    driver, hid = connected()
    seen = []
    for report in (BUTTON_RIGHT, BUTTON_RIGHT, BUTTON_NONE, BUTTON_BOTH, BUTTON_NONE, BUTTON_RIGHT):
        hid.queue.append(report)
        seen.append(driver.poll(len(seen) * 0.01, None).gripper)
    assert seen == [Gripper.CLOSE, Gripper.CLOSE, Gripper.CLOSE, Gripper.OPEN, Gripper.OPEN, Gripper.CLOSE]


def test_a_deflection_without_reports_goes_stale_and_stops() -> None:
    driver, hid = connected()
    hid.queue += [BUTTON_LEFT, report1(200, 0, 0)]
    assert driver.poll(0.0, None).enable
    assert driver.poll(driver.stale_after_s - 0.01, None).enable
    cmd = driver.poll(driver.stale_after_s + 0.01, None)
    assert not cmd.enable and cmd.twist == (0.0,) * 6 and driver.health.state is HealthState.STALE
    hid.queue.append(report1(200, 0, 0))
    assert driver.poll(driver.stale_after_s + 0.02, None).enable


def test_read_error_stops_motion_and_reports_a_fault() -> None:
    driver, hid = connected()
    hid.queue += [BUTTON_LEFT, report1(200, 0, 0)]
    assert driver.poll(0.0, None).enable
    hid.error = OSError("read error")
    assert not driver.poll(0.01, None).enable
    assert driver.health.state is HealthState.FAULT and "stopped responding" in driver.health.message
    assert driver.poll(0.02, None) is None and hid.closed == 1
    driver.disconnect()
    assert hid.closed == 1


def test_no_device_fails_at_connect_with_a_clear_message() -> None:
    hid = pytest.importorskip("hid")
    if any((d["vendor_id"], d["product_id"]) in PRODUCTS for d in hid.enumerate()):
        pytest.skip("a real SpaceMouse is plugged in")
    driver = PLUGIN.make(DriverContext(("j",), np.zeros(1), np.zeros(1), np.zeros(1)))
    with pytest.raises(DriverError, match="no 3Dconnexion SpaceMouse found"):
        driver.connect()
    assert driver.health.state is HealthState.DISCONNECTED
    driver.disconnect()


def test_cli_flags_and_validation() -> None:
    config = SpaceMouseConfig(signs=(1.0, 1.0, 1.0, -1.0, -1.0, -1.0), speed_scale=0.3)
    driver = PLUGIN.make(DriverContext(("j",), np.zeros(1), np.zeros(1), np.zeros(1), config=config))
    assert driver.config.signs == (1.0, 1.0, 1.0, -1.0, -1.0, -1.0) and driver.config.speed_scale == 0.3
    with pytest.raises(ConfigError, match="six values of 1 or -1"):
        SpaceMouseConfig(signs=(1.0, 2.0, 1.0, 1.0, 1.0, 1.0))
    with pytest.raises(ConfigError, match="--spacemouse-full-scale"):
        SpaceMouseConfig(full_scale=0.0)

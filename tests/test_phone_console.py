"""Console keys as the buttons of the apps that send none, "release then press again", re-pairing after silence
and by the operator, replay protection, the bind warning, and what is recorded and shown (UDP on 127.0.0.1)."""

from __future__ import annotations

import logging
import math
import time

import numpy as np
import pytest

from drivers.phone.app_streams import AppStream
from drivers.phone.console import CONSOLE_KEYS, KEY_BUTTONS, buttons_from_keys
from drivers.phone.driver import PhoneDriver
from drivers.phone.emulator import datagrams
from drivers.phone.packets import BUTTON_NAMES, PhoneButtons
from drivers.phone.scripts import PhonePose
from tests.device_rigs import UdpSender

KEY = b"correct horse battery staple"
TILTED = PhonePose(azimuth=0.0, pitch=-math.radians(30))


@pytest.fixture
def phone():
    driver = PhoneDriver("127.0.0.1", 0)
    driver.connect()
    senders = [UdpSender(driver), UdpSender(driver)]
    yield driver, senders
    for sender in senders:
        sender.close()
    driver.disconnect()


def stream(sender: UdpSender, app: AppStream, pose: PhonePose = TILTED, t_s: float = 0.0):
    cmd = None
    for packet in app.datagrams(pose, t_s):
        cmd = sender.send(packet)
    return cmd


def project(sender: UdpSender, seq: int, buttons: PhoneButtons, key: bytes | None = None):
    return sender.send(datagrams(PhonePose(buttons=buttons), "project", seq, 1.0, key)[0])


def keys(driver: PhoneDriver, *held: str):
    driver.on_console_keys(frozenset(held))
    return driver.poll(time.monotonic(), None)


def test_every_button_has_a_key_and_the_keys_are_declared() -> None:
    assert set(KEY_BUTTONS.values()) == set(BUTTON_NAMES)
    assert PhoneDriver.console_keys == CONSOLE_KEYS and set(KEY_BUTTONS) < set(CONSOLE_KEYS)
    assert buttons_from_keys({"space", "w", "return", "f12"}) == PhoneButtons(actuate=True, forward=True, tool=True)


def test_console_keys_drive_an_app_phone(phone) -> None:
    driver, (sender, _) = phone
    stream(sender, AppStream("sensagram"))
    assert not keys(driver).enable
    cmd = keys(driver, "space", "up")
    assert cmd.enable and cmd.gripper.value == "close"
    np.testing.assert_allclose(cmd.twist[:3], [0.0, math.sqrt(0.75), 0.5], atol=2e-3)
    np.testing.assert_allclose(keys(driver, "space", "s").twist[:3], [0.0, -math.sqrt(0.75), -0.5], atol=2e-3)
    assert keys(driver, "space", "return").gripper.value == "open"
    assert not np.any(keys(driver, "up").twist[3:]) and not keys(driver, "up").enable  # arrows without dead-man
    state = driver.raw_state()
    assert (state["console_forward"], state["console_actuate"], state["deadman_armed"]) == (1.0, 0.0, 1.0)


def test_a_dead_man_held_before_the_phone_streams_needs_a_fresh_press(phone) -> None:
    driver, (sender, _) = phone
    driver.on_console_keys(frozenset({"space", "up"}))
    cmd = stream(sender, AppStream("sensorstream"))
    assert not cmd.enable and "press it again" in driver.health.message
    assert not keys(driver, "space", "up").enable
    keys(driver, "up")
    assert keys(driver, "space", "up").enable


def test_after_a_watchdog_trip_the_console_dead_man_needs_a_fresh_press(phone) -> None:
    driver, (sender, _) = phone
    app = AppStream("sensagram")
    stream(sender, app)
    keys(driver)
    assert keys(driver, "space").enable
    time.sleep(driver.stale_after_s + 0.05)
    assert not keys(driver, "space").enable and driver.counters()["watchdog_trips"] == 1
    stream(sender, app, t_s=1.0)
    assert not keys(driver, "space").enable  # held through the silence: no motion when the phone returns
    keys(driver)
    assert keys(driver, "space").enable


def test_console_keys_not_reported_for_the_watchdog_count_as_released(phone) -> None:
    driver, (sender, _) = phone
    app = AppStream("sensagram")
    stream(sender, app)
    keys(driver)
    assert keys(driver, "space").enable
    time.sleep(driver.stale_after_s + 0.05)
    cmd = stream(sender, app, t_s=1.0)  # the phone is fresh, the console went quiet
    assert not cmd.enable and driver.raw_state()["console_actuate"] == 0.0


def test_project_packets_keep_their_own_buttons(phone) -> None:
    driver, (sender, _) = phone
    keys(driver, "space", "up")
    assert not project(sender, 1, PhoneButtons()).enable  # the console does not press the phone's dead-man
    assert project(sender, 2, PhoneButtons(actuate=True)).enable


def test_after_a_watchdog_trip_the_phones_dead_man_needs_a_fresh_press(phone) -> None:
    driver, (sender, _) = phone
    assert project(sender, 1, PhoneButtons(actuate=True)).enable
    time.sleep(driver.stale_after_s + 0.05)
    assert not driver.poll(time.monotonic(), None).enable
    assert not project(sender, 2, PhoneButtons(actuate=True)).enable
    project(sender, 3, PhoneButtons())
    assert project(sender, 4, PhoneButtons(actuate=True)).enable


def test_unsigned_replays_are_dropped_even_after_the_link_went_quiet(phone) -> None:
    driver, (sender, _) = phone
    project(sender, 10, PhoneButtons())
    project(sender, 11, PhoneButtons())
    time.sleep(driver.stale_after_s + 0.05)
    project(sender, 11, PhoneButtons(actuate=True))
    assert driver.counters()["replayed"] == 1 and driver.counters()["accepted"] == 2


def test_a_restarted_app_re_pairs_after_the_watchdog(phone, caplog) -> None:
    driver, (first, restarted) = phone
    app = AppStream("sensorstream")
    stream(first, app)
    stream(restarted, app)
    assert driver.counters()["foreign_sender"] == 1 and driver.peer == first.sock.getsockname()
    time.sleep(driver.stale_after_s + 0.05)
    with caplog.at_level(logging.WARNING, logger="drivers.phone.driver"):
        stream(restarted, app, t_s=1.0)
    assert driver.peer == restarted.sock.getsockname() and driver.counters()["re_paired"] == 1
    assert "re-paired with 127.0.0.1" in caplog.text
    stream(first, app, t_s=1.1)  # the old sender is now the foreign one
    assert driver.counters()["foreign_sender"] == 2


def test_with_a_pair_key_only_a_signed_newer_sender_takes_over() -> None:
    driver = PhoneDriver("127.0.0.1", 0, pair_key=KEY)
    driver.connect()
    phone, other = UdpSender(driver), UdpSender(driver)
    try:
        captured = datagrams(PhonePose(buttons=PhoneButtons(actuate=True)), "project", 500, 1.0, KEY)[0]
        phone.send(captured)
        project(phone, 501, PhoneButtons(), KEY)
        time.sleep(driver.stale_after_s + 0.05)
        other.send(captured)  # a replay of a signed packet, from elsewhere
        project(other, 900, PhoneButtons(actuate=True))  # unsigned
        stream(other, AppStream("sensagram"))  # an app cannot sign
        assert driver.peer == phone.sock.getsockname()
        assert driver.counters()["replayed"] == 1 and driver.counters()["bad_hmac"] == 3
        assert not project(other, 901, PhoneButtons(actuate=True), KEY).enable  # signed: takes over, re-press due
        assert driver.peer == other.sock.getsockname() and driver.counters()["re_paired"] == 1
    finally:
        phone.close()
        other.close()
        driver.disconnect()


def test_the_operator_re_pairs_from_the_console(phone) -> None:
    driver, (first, second) = phone
    app = AppStream("sensagram")
    stream(first, app)
    keys(driver)
    assert keys(driver, "space").enable
    cmd = keys(driver, "space", "p")
    assert driver.peer is None and not cmd.enable and driver.counters()["operator_unpair"] == 1
    keys(driver, "space", "p")  # still held: forgets once
    assert driver.counters()["operator_unpair"] == 1
    assert not stream(second, app).enable and driver.peer == second.sock.getsockname()
    keys(driver)
    assert keys(driver, "space").enable


def test_listening_on_every_interface_without_a_key_is_said_loudly(caplog) -> None:
    assert PhoneDriver().bind == "127.0.0.1"
    driver = PhoneDriver("0.0.0.0", 0)
    with caplog.at_level(logging.WARNING, logger="drivers.phone.driver"):
        driver.connect()
    try:
        assert "without --phone-pair-key" in caplog.text and "open to the network" in driver.health.message
    finally:
        driver.disconnect()


def test_the_console_strip_shows_the_keys_and_the_held_buttons(phone) -> None:
    pygame = pytest.importorskip("pygame")
    driver, (sender, _) = phone
    surface = pygame.Surface((960, 120))
    driver.attach_surface(surface)
    stream(sender, AppStream("sensagram"))
    keys(driver)
    before = pygame.image.tobytes(surface, "RGB")
    keys(driver, "space", "up")
    after = pygame.image.tobytes(surface, "RGB")
    assert before != after and len(set(after)) > 2
    assert "dead-man + forward" in driver.console_lines()[1]

"""The phone driver's status downlink over real UDP on 127.0.0.1: lights back to the paired phone, signed with
the pairing key, vibrate on limit or contact onset, the rate, nothing to apps that cannot listen, the emulator."""

from __future__ import annotations

import socket
import subprocess
import sys
import time

import pytest

from app.core.errors import ConfigError
from app.core.feedback import Feedback, LightState
from drivers.phone.downlink import Status, StatusLight, StatusSchedule, encode_status
from drivers.phone.driver import PhoneDriver
from drivers.phone.emulator import PhonePose, datagrams
from drivers.phone.packets import PacketRejected, PhoneButtons
from drivers.phone.status_listener import StatusListener, decode_status, describe_status
from tests.conftest import ROOT
from tests.device_rigs import UdpSender

KEY = b"correct horse battery staple"
ACTUATED = LightState("actuated", "orange", (255, 140, 0), "phone paired")
ACTIVE = LightState("active", "amber", (255, 191, 0))


def fast() -> StatusSchedule:
    """A schedule with 1 ms slots: tests send one status per call after :func:`next_slot`."""
    return StatusSchedule(rate_hz=1000.0, max_rate_hz=1000.0)


def next_slot() -> None:
    time.sleep(0.0015)


@pytest.fixture
def paired():
    """A keyed driver paired with a project-format sender on 127.0.0.1."""
    driver = PhoneDriver("127.0.0.1", 0, pair_key=KEY, status=fast())
    driver.connect()
    sender = UdpSender(driver)
    sender.send(datagrams(PhonePose(0.0, 0.0, 0.0, PhoneButtons()), "project", 1, 0.0, KEY)[0])
    assert driver.peer == sender.sock.getsockname()
    yield driver, sender
    sender.close()
    driver.disconnect()


def receive(sock: socket.socket, key: bytes | None = KEY, timeout_s: float = 1.0) -> Status:
    sock.settimeout(timeout_s)
    return decode_status(sock.recv(4096), key)


def test_the_paired_phone_gets_the_lights_signed(paired) -> None:
    driver, sender = paired
    driver.send_feedback(Feedback(1.5, ACTUATED, ACTIVE, "position", 0.4, in_contact=False))
    sender.sock.settimeout(1.0)
    data = sender.sock.recv(4096)
    status = decode_status(data, KEY)
    assert status.interface == StatusLight("actuated", "orange", (255, 140, 0), "phone paired")
    assert status.manipulator.colour == "amber" and status.limiter == "position" and status.severity == 0.4
    assert status.time_s == 1.5 and driver.counters()["status_sent"] == 1
    with pytest.raises(PacketRejected) as err:
        decode_status(data, b"another key of the right length")
    assert err.value.counter == "bad_hmac"
    assert driver.feedback_state()["led_r"] == 255.0


def test_vibrate_once_on_limit_onset_and_on_contact_onset(paired) -> None:
    driver, sender = paired
    ticks = [Feedback(0.0), Feedback(0.01, limiter="velocity", severity=0.2),
             Feedback(0.02, limiter="velocity", severity=0.3), Feedback(0.03, limiter="velocity", in_contact=True),
             Feedback(0.04, in_contact=True), Feedback(0.05), Feedback(0.06, limiter="position", severity=1.0)]
    vibrations, recorded = [], []
    for feedback in ticks:
        next_slot()
        driver.send_feedback(feedback)
        recorded.append(driver.feedback_state()["vibrate_ms"])
        vibrations.append(receive(sender.sock).vibrate_ms)
    assert vibrations == [0, 200, 0, 120, 0, 0, 200] == recorded


def test_status_sequence_numbers_rise_and_a_replay_is_not_shown(paired) -> None:
    driver, sender = paired
    listener = StatusListener(sender.sock, KEY)
    for t in range(3):
        next_slot()
        driver.send_feedback(Feedback(0.01 * t))
    deadline = time.monotonic() + 1.0
    while listener.accepted < 3 and time.monotonic() < deadline:
        listener.drain()
    seqs = [s.seq for s in listener.received]
    assert len(seqs) == 3 and seqs == sorted(seqs) and len(set(seqs)) == 3
    sender.sock.sendto(encode_status(listener.received[0], KEY), sender.sock.getsockname())  # a replayed status
    time.sleep(0.05)
    assert listener.drain() == [] and listener.rejected == 1


def test_the_schedule_sends_at_its_rate_and_changes_at_once() -> None:
    schedule = StatusSchedule(rate_hz=10.0, max_rate_hz=50.0)
    idle, lit = Status(0, 0.0), Status(0, 0.0, StatusLight("on", "green", (0, 200, 60)))
    sent = [schedule.next(status, t) is not None for status, t in
            [(idle, 0.0), (idle, 0.05), (idle, 0.1), (lit, 0.11), (lit, 0.13), (idle, 0.135), (idle, 0.16)]]
    assert sent == [True, False, True, False, True, False, True]  # 10 Hz; a change waits at most 20 ms
    with pytest.raises(ConfigError, match="rate_hz"):
        StatusSchedule(rate_hz=0.0)


def test_apps_that_cannot_listen_get_no_status() -> None:
    driver = PhoneDriver("127.0.0.1", 0, status=fast())
    driver.connect()
    sender = UdpSender(driver)
    try:
        sender.send(datagrams(PhonePose(0.0, 0.0, 0.0, PhoneButtons()), "sensagram", 1, 0.0, None)[0])
        driver.send_feedback(Feedback(0.0, ACTUATED, limiter="position"))
        sender.sock.settimeout(0.1)
        with pytest.raises(TimeoutError):
            sender.sock.recv(4096)
        assert "status_sent" not in driver.counters() and driver.feedback_state() == {}
    finally:
        sender.close()
        driver.disconnect()


def test_garbage_status_is_refused_by_the_phone_side() -> None:
    good = encode_status(Status(5, 1.0, vibrate_ms=200))
    assert decode_status(good).vibrate_ms == 200 and "vibrate 200 ms" in describe_status(decode_status(good))
    for bad in (b"\xff\xfe", b"{}", good.replace(b'"status"', b'"command"'), good.replace(b"1.0", b"NaN"),
                good.replace(b"200", b"true")):
        with pytest.raises(PacketRejected):
            decode_status(bad)


def test_the_emulator_prints_the_status_it_receives() -> None:
    driver = PhoneDriver("127.0.0.1", 0, pair_key=KEY, status=fast())
    driver.connect()
    port = driver.address[1]
    cmd = [sys.executable, "-m", "drivers.phone.emulator", "--to", f"127.0.0.1:{port}", "--duration", "1.5",
           "--pair-key", KEY.decode(), "--rate", "50"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 5.0
        while driver.peer is None and time.monotonic() < deadline:
            driver.poll(time.monotonic(), None)
            time.sleep(0.005)
        driver.send_feedback(Feedback(0.0, ACTUATED, ACTIVE, "position", 0.5))
        out = proc.communicate(timeout=10)[0]
    finally:
        proc.kill()
        proc.wait(timeout=10)
        driver.disconnect()
    assert "status: interface actuated (orange): phone paired; arm active (amber); limiter position 0.50; " \
           "vibrate 200 ms" in out
    assert "received 1 status datagrams (0 rejected)" in out

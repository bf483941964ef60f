"""``emulate phone``: one-line errors for impossible flags, and each app format driving the driver over UDP."""

from __future__ import annotations

import socket
import threading
import time

import pytest

from drivers.phone.driver import PhoneDriver
from drivers.phone.emulator import main


@pytest.mark.parametrize(("flags", "message"), [
    (["--from-port", "99999"], "0..65535"),
    (["--duration", "-1"], "--duration must be a finite number > 0"),
    (["--duration", "inf"], "--duration must be a finite number > 0"),
    (["--rate", "1e9"], "at most 1000"),
    (["--rate", "nan"], "--rate must be"),
    (["--format", "sensagram", "--pair-key", "a long secret"], "--pair-key needs --format project"),
    (["--pair-key", "short"], "at least 8 bytes"),
    (["--format", "sensagram", "--sensors", "gravity,pressure"], "sensagram cannot stream ['pressure']"),
])
def test_impossible_flags_are_one_line_errors(capsys, flags: list[str], message: str) -> None:
    with pytest.raises(SystemExit) as caught:
        main(["--to", "127.0.0.1:9", *flags])
    assert caught.value.code == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_a_busy_source_port_is_a_one_line_error(capsys) -> None:
    busy = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    busy.bind(("0.0.0.0", 0))
    try:
        assert main(["--to", "127.0.0.1:9", "--from-port", str(busy.getsockname()[1]), "--duration", "0.1"]) == 1
    finally:
        busy.close()
    assert "choose another --from-port" in capsys.readouterr().err


@pytest.mark.parametrize("fmt", ["sensagram", "sensorstream", "sensorstream-v2"])
def test_app_formats_move_the_arm_with_the_console_keys(capsys, fmt: str) -> None:
    driver = PhoneDriver("127.0.0.1", 0)
    driver.connect()
    argv = ["--to", f"127.0.0.1:{driver.address[1]}", "--format", fmt, "--duration", "1.0", "--rate", "100",
            "--script", "point"]
    codes: list[int] = []
    thread = threading.Thread(target=lambda: codes.append(main(argv)))
    thread.start()
    moving = False
    try:
        while thread.is_alive():
            streaming = driver.health.state.value == "ok" and driver.counters()["accepted"] > 20
            driver.on_console_keys(frozenset({"space", "w"} if streaming else ()))
            cmd = driver.poll(time.monotonic(), None)
            moving = moving or bool(cmd is not None and cmd.enable and cmd.twist[1] > 0.5)
            time.sleep(0.01)
    finally:
        thread.join(timeout=5)
        driver.disconnect()
    assert codes == [0] and moving
    counts = driver.counters()
    assert counts["accepted"] > 50 and counts["accepted"] == counts["received"]
    assert "sends no buttons" in capsys.readouterr().out

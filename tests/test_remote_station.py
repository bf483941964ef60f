"""The station in this process against a remote driver in this process, over real Zenoh on loopback: the served
feedback reaches the station's own driver, the console shows the served lights and camera frames, a command is
stamped on the server clock, and closing the console window ends the station."""

from __future__ import annotations

import time

import cv2
import numpy as np
import pygame

from app.core.command import Gripper
from app.core.feedback import Feedback, LightState
from app.core.observation import Observation
from app.core.remote.info import SessionDescription
from app.core.remote.keys import KeySpace
from app.core.remote.messages import FrameMessage
from app.core.remote.state import StateMessage
from app.remote.link import StationLink
from app.remote.station import Station, StationConfig
from drivers.remote.config import RemoteConfig
from drivers.remote.driver import RemoteDriver
from tests.conftest import ConstantDriver
from tests.remote_rigs import free_endpoint, session_id

RED = LightState("fault", "red", (230, 30, 30), "e-stop")


class Listening(ConstantDriver):
    """Holds the dead-man released and keeps the feedback it is sent."""

    def __init__(self) -> None:
        super().__init__(enable=False)
        self.feedback: list[Feedback] = []

    def send_feedback(self, feedback: Feedback) -> None:
        self.feedback.append(feedback)


def _jpeg() -> bytes:
    image = np.zeros((120, 160, 3), np.uint8)
    image[:, :, 1] = 200  # green
    return cv2.imencode(".jpg", image)[1].tobytes()


def test_the_station_hands_feedback_to_its_driver_and_shows_lights_and_frames() -> None:
    endpoint, sid = free_endpoint(), session_id()
    server = RemoteDriver(RemoteConfig(session_id=sid, listen=endpoint))
    server.describe(SessionDescription("empty", 100.0, 0.1, ("a", "b"), (-1.0, -1.0), (1.0, 1.0), (0.0, 0.0),
                                       ("head",)))
    server.connect()
    local = Listening()
    cfg = StationConfig(connect=endpoint, session_id=sid, station="s1", headless=False, console_hz=240.0)
    station = Station(StationLink(KeySpace(sid), cfg.link, "s1"), cfg, lambda info: local)
    try:
        station.start()
        t0 = time.monotonic()
        while station.holder != "s1" and time.monotonic() - t0 < 10:  # the claim, answered by the server's poll
            server.poll(0.0, None)
            server.publish("state", StateMessage(1, 0.01, server.clock(), server.control.holder, q=(0.2, -0.3),
                                                 qd=(0.0, 0.0)).encode())
            station.step()
            time.sleep(0.005)
        assert station.holder == "s1"
        sent = Feedback(0.02, RED, LightState("on", "blue", (40, 110, 255)), "velocity", 0.5, (0.8, 0.7),
                        gripper=Gripper.CLOSE, estop=True)
        server.send_feedback(sent)
        server.publish_frame("head", FrameMessage(0.02, server.clock(), _jpeg()).encode())
        while (not local.feedback or "head" not in station.view.cameras) and time.monotonic() - t0 < 10:
            station.step()
            time.sleep(0.005)
        assert local.feedback[-1] == sent  # the station's own driver gets the server's feedback
        station.console._last_s = -1.0
        assert station.step()
        screen, y = station.console.window.screen, station.console.window.status_y
        assert tuple(screen.get_at((26, y + 16)))[:3] == (230, 30, 30)  # the served interface light
        assert tuple(screen.get_at((26, y + 46 + 16)))[:3] == (40, 110, 255)
        pixel = screen.get_at((160, 200))
        assert pixel.g > 150 and pixel.r < 60  # the served head frame, not an empty tile
        server.poll(1.0, None)
        cmd = server.poll(1.0, Observation(0.0, np.zeros(2), np.zeros(2), np.zeros(3), np.eye(3)))
        while cmd is None and time.monotonic() - t0 < 10:
            station.step()
            cmd = server.poll(1.0, None)
        assert cmd is not None and 1.0 - 0.5 < cmd.timestamp_s <= 1.0  # re-stamped by its end-to-end age
        pygame.event.post(pygame.event.Event(pygame.QUIT))
        assert not station.step() and station.end_reason == "console_closed"
    finally:
        station.close()
        server.disconnect()


def test_garbage_from_the_holder_never_moves_the_arm_and_is_counted() -> None:
    from app.core.command import OperatorCommand
    from app.core.remote.messages import CommandMessage, EstopMessage

    endpoint, sid = free_endpoint(), session_id()
    server = RemoteDriver(RemoteConfig(session_id=sid, listen=endpoint))
    server.connect()
    keys = KeySpace(sid)
    station = StationLink(keys, RemoteConfig(session_id=sid, listen="", connect=endpoint).link, "s1")
    station.open()
    rng = np.random.default_rng(7)
    try:
        deadline = time.monotonic() + 10
        while server.control.holder != "s1" and time.monotonic() < deadline:
            server.poll(0.0, None)
            station.control(True, timeout_s=0.05)
        station.send_command(1, OperatorCommand(timestamp_s=server.clock()))  # released: armed
        held = CommandMessage(2, OperatorCommand(timestamp_s=server.clock(), enable=True, twist=(0.5,) + (0.0,) * 5))
        clean = held.encode()
        payloads = [rng.integers(0, 256, int(rng.integers(0, 120)), dtype=np.uint8).tobytes() for _ in range(150)]
        for _ in range(150):  # the held command with one bit flipped or cut short
            data = bytearray(clean)
            if rng.random() < 0.5:
                bit = int(rng.integers(len(data) * 8))
                data[bit // 8] ^= 1 << (bit % 8)
            else:
                del data[int(rng.integers(len(data))):]
            payloads.append(bytes(data))
        payloads.append(EstopMessage(1, 0.0).encode())  # a well-formed message of another kind on the command key
        moved = []
        for data in payloads:
            station.z.put(keys.command("s1"), data)
            time.sleep(0.001)
            cmd = server.poll(1.0, None)
            if cmd is not None and cmd.enable:
                moved.append(data)
        time.sleep(0.05)
        cmd = server.poll(1.0, None)
        assert moved == [] and (cmd is None or not cmd.enable)
        # commands are sent express with CongestionControl.DROP: under load a few may be dropped, never accepted
        assert server.counters()["malformed"] >= 240 and server.counters()["received"] == 1
    finally:
        station.close()
        server.disconnect()

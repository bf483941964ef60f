"""Real transports for the master-arm and phone tests: a pty fed by the emulator's frame generator, and UDP
senders on 127.0.0.1. Every wait is bounded so no test can hang."""

from __future__ import annotations

import socket
import time
from collections.abc import Callable

import numpy as np

from app.core.command import OperatorCommand
from drivers.base import Driver
from drivers.master_arm.driver import MasterArmDriver
from drivers.master_arm.emulator import MasterArmEmulator, PtyPort, Streamer
from drivers.master_arm.protocol import BUTTON_ACTUATE, N_ENCODERS
from drivers.phone.driver import PhoneDriver

HMM_JOINTS = ("shoulder_yaw", "shoulder_pitch", "upper_arm_roll", "elbow", "forearm_roll", "wrist_pitch", "wrist_yaw")
LIMIT_RAD = np.full(7, 2.0)
WAIT_S = 1.0


class SetPose:
    """A master-arm script the test sets directly: joint angles [rad] (7,) and button bits."""

    def __init__(self, angles: np.ndarray | None = None, buttons: int = 0) -> None:
        self.angles = np.zeros(N_ENCODERS) if angles is None else np.asarray(angles, dtype=float)
        self.buttons = buttons

    def __call__(self, t_s: float, hold_s: float) -> tuple[np.ndarray, int]:
        return self.angles.copy(), self.buttons


class MasterArmLink:
    """A pty whose master end the test writes emulator frames into; the driver opens :attr:`port.name`."""

    def __init__(self, script: Callable | None = None, noise_counts: int = 0, seed: int = 0) -> None:
        self.pose = SetPose()
        self.port = PtyPort()
        self.emulator = MasterArmEmulator(script or self.pose, noise_counts=noise_counts, seed=seed)
        self.t_s = 0.0  # microcontroller time [s] of the last frame: follows the wall clock, as real firmware's does
        self._t0 = time.monotonic()

    def driver(self, **kwargs: object) -> MasterArmDriver:
        args = dict(joint_names=HMM_JOINTS, lower=-LIMIT_RAD, upper=LIMIT_RAD, home=np.zeros(7), port=self.port.name)
        args.update(kwargs)
        return MasterArmDriver(**args)

    def connect(self, driver: MasterArmDriver) -> None:
        """Connect (calibrate) while a background streamer sends frames, then stop it: the test writes next."""
        streamer = Streamer(self.emulator, self.port, 200.0).start()
        try:
            driver.connect()
        finally:
            streamer.stop()
            self.t_s = max(self.t_s, streamer.elapsed_s)
            self.sync_clock()

    def sync_clock(self) -> None:
        """Let the microcontroller clock run on from :attr:`t_s` with the wall clock (after a streamer stopped)."""
        self._t0 = time.monotonic() - self.t_s

    def write_frame(self, angles: np.ndarray, buttons: int) -> None:
        """Write one clean frame with ``angles`` [rad] (7,) and ``buttons`` without polling (a session polls)."""
        self.pose.angles = np.asarray(angles, dtype=float)
        self.pose.buttons = buttons
        self.t_s = max(self.t_s + 1e-4, time.monotonic() - self._t0)
        assert self.port.write(self.emulator.wire_bytes(self.t_s)), "the pty buffer is full: nobody reads it"

    def send(self, driver: MasterArmDriver, data: bytes) -> OperatorCommand | None:
        """Write ``data`` and poll until the driver has read all of it; returns the last command."""
        before = driver.counters().get("bytes", 0)
        assert self.port.write(data)
        deadline = time.monotonic() + WAIT_S
        cmd = driver.poll(time.monotonic(), None)
        while driver.counters().get("bytes", 0) < before + len(data):
            assert time.monotonic() < deadline, "the driver never read the bytes written to the pty"
            time.sleep(0.0005)
            cmd = driver.poll(time.monotonic(), None)
        return cmd

    def frame(self, driver: MasterArmDriver, angles: np.ndarray | None = None,
              buttons: int = BUTTON_ACTUATE) -> OperatorCommand | None:
        """Send one clean frame with ``angles`` [rad] (7,) and ``buttons``."""
        if angles is not None:
            self.pose.angles = np.asarray(angles, dtype=float)
        self.pose.buttons = buttons
        self.t_s = max(self.t_s + 1e-4, time.monotonic() - self._t0)
        return self.send(driver, self.emulator.wire_bytes(self.t_s))

    def arm(self, driver: MasterArmDriver) -> OperatorCommand | None:
        """Release then press the dead-man so the driver enables motion."""
        self.frame(driver, buttons=0)
        return self.frame(driver, buttons=BUTTON_ACTUATE)

    def close(self) -> None:
        self.port.close()


class UdpSender:
    """A UDP socket on 127.0.0.1 sending to a phone driver and polling until the driver saw the datagram."""

    def __init__(self, driver: PhoneDriver) -> None:
        self.driver = driver
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.target = ("127.0.0.1", driver.address[1])

    def send(self, data: bytes) -> OperatorCommand | None:
        """Send one datagram and poll until the driver has received it; returns the last command."""
        before = self.driver.counters().get("received", 0)
        self.sock.sendto(data, self.target)
        return poll_until(self.driver, lambda: self.driver.counters().get("received", 0) > before)

    def close(self) -> None:
        self.sock.close()


def poll_until(driver: Driver, done: Callable[[], bool]) -> OperatorCommand | None:
    """Poll ``driver`` until ``done()`` (at most :data:`WAIT_S`); returns the last command."""
    deadline = time.monotonic() + WAIT_S
    cmd = driver.poll(time.monotonic(), None)
    while not done():
        assert time.monotonic() < deadline, "the driver never received the datagram"
        time.sleep(0.0005)
        cmd = driver.poll(time.monotonic(), None)
    return cmd

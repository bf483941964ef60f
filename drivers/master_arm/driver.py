"""The master-arm driver: reads the microcontroller's frames over serial and turns them into joint targets.

Every frame is checked (COBS, length, CRC, version, sequence, each AS5040 word) and whatever fails is counted
and ignored: a joint whose word is invalid holds its last valid target. When frames stop, or any used encoder
stays invalid, for longer than the watchdog [s] the driver reports FAULT and commands no motion; motion
resumes only after the actuation button has been released and pressed again on a healthy link.

Downlink (:mod:`drivers.master_arm.downlink`): after every tick the loop's Feedback becomes, at most
``downlink_hz`` times a second, a frame with the interface LED, the manipulator light, flags and seven
force-feedback commands (:mod:`drivers.master_arm.force_feedback`; none unless the dead-man is held on a trusted
link); writing it never blocks the uplink.
"""

from __future__ import annotations

import time
from collections import Counter
from pathlib import Path

import numpy as np
import serial

from app.core.command import Gripper, Mode, OperatorCommand, stop_command
from app.core.errors import DriverError
from app.core.feedback import Feedback
from app.core.observation import Observation
from drivers.base import Driver, Health, HealthState
from drivers.master_arm.calibration import Calibration, capture
from drivers.master_arm.clutch import Clutch
from drivers.master_arm.force_feedback import ForceFeedbackLaw
from drivers.master_arm.protocol import N_ENCODERS, Deframer, Frame, FrameError, decode_frame, word_angle_counts
from drivers.master_arm.protocol import word_error as encoder_error
from drivers.master_arm.sender import DownlinkSender

READ_CHUNK_BYTES = 4096
MAX_SEQ_GAP = 1000  # frames a sequence may skip (5 s at 200 Hz); a larger jump is a restart or a forged frame
CLOCK_DRIFT = 200e-6  # microcontroller vs host clock rate error [s/s] the arrival-time estimate tolerates


class MasterArmDriver(Driver):
    """Serial master arm (see the module docstring and :mod:`drivers.master_arm.protocol`).

    Args:
        joint_names, lower, upper, home: the slave arm's joints, limits [rad] (n,) and start pose [rad] (n,).
        port: serial device or pyserial URL (``/dev/ttyACM0``, ``/dev/pts/3``, ``socket://host:port``).
        baud: serial rate [bit/s] (ignored by pseudo-terminals).
        calibration_path: JSON calibration to reuse (or to write after capturing one); None: capture, don't save.
        recalibrate: capture a new calibration even if ``calibration_path`` exists (its signs/scales are kept).
        watchdog_s: frame / encoder silence [s] after which the command is no motion.
        calibration_s: time [s] the arm is sampled for zeroing; max_spread_counts: allowed motion meanwhile.
        connect_timeout_s: time [s] ``connect`` waits for enough valid frames to calibrate.
        force_feedback: the force-feedback law (None: :class:`ForceFeedbackLaw` defaults).
        downlink_hz: downlink frames per second at most [Hz].
    """

    name = "master_arm"
    live = True  # a person in real time: the loop is paced to the wall clock

    def __init__(self, joint_names: tuple[str, ...], lower: np.ndarray, upper: np.ndarray, home: np.ndarray,
                 port: str, baud: int = 115200, calibration_path: Path | None = None, recalibrate: bool = False,
                 watchdog_s: float = 0.1, calibration_s: float = 0.3, max_spread_counts: float = 4.0,
                 connect_timeout_s: float = 2.0, force_feedback: ForceFeedbackLaw | None = None,
                 downlink_hz: float = 50.0) -> None:
        if not watchdog_s > 0 or not calibration_s > 0 or not connect_timeout_s > calibration_s:
            raise DriverError("master_arm: need watchdog_s > 0 and connect_timeout_s > calibration_s > 0 [s]")
        self.joint_names = tuple(joint_names)
        self.lower, self.upper, self.home = np.asarray(lower), np.asarray(upper), np.asarray(home)  # (n,) [rad]
        self.port, self.baud = port, baud
        self.calibration_path, self.recalibrate = calibration_path, recalibrate
        self.stale_after_s = watchdog_s
        self.calibration_s, self.max_spread_counts = calibration_s, max_spread_counts
        self.connect_timeout_s = connect_timeout_s
        self.force_feedback = force_feedback or ForceFeedbackLaw()
        self.downlink_hz = downlink_hz
        self.downlink = DownlinkSender(self.lower, self.upper, self.force_feedback, downlink_hz)
        self.calibration: Calibration | None = None
        self._serial: serial.SerialBase | None = None
        self._counts = Counter[str]()
        self._reset_state()

    def _reset_state(self) -> None:
        self._deframer = Deframer()
        self._angles = np.zeros(N_ENCODERS)  # last valid counts per encoder
        self._valid_t = np.full(N_ENCODERS, -np.inf)  # monotonic time [s] of each encoder's last valid word
        self._frame_t = -np.inf  # monotonic time [s] the newest valid frame was read
        self._last: Frame | None = None
        self._jump: Frame | None = None  # a frame that broke the sequence, kept until the next one confirms it
        self._buttons_valid = False  # the newest frame's buttons count: at least one encoder word it carries is valid
        self._frame_dt_s = 0.0
        self._mcu_s = 0.0  # unwrapped microcontroller time [s] of the newest frame
        self._offset_s: float | None = None  # min over frames of (read time - mcu time) [s]: the fastest delivery
        self._offset_t = 0.0
        self._arrival_t = -np.inf  # estimated monotonic time [s] the newest frame reached the host
        self._fault = "not connected"
        self._link_error = ""
        self._armed = False
        self._channels = np.zeros(0, dtype=int)  # encoder channels the calibration uses
        self._connected_t = -np.inf
        self.clutch = Clutch(self.lower, self.upper)  # bit 2 of the buttons: drivers/master_arm/clutch.py

    # -- connection ---------------------------------------------------------------------------------------
    def connect(self) -> None:
        try:
            self._serial = serial.serial_for_url(self.port, baudrate=self.baud, timeout=0, write_timeout=0)
            self._serial.reset_input_buffer()
        except (serial.SerialException, OSError, ValueError) as exc:
            self._serial = None
            raise DriverError(f"cannot open master-arm serial port {self.port!r}: {exc}. Check the cable and the port "
                              "name (ls /dev/ttyACM* /dev/ttyUSB*), that you are in the dialout group, or run "
                              "`python main.py emulate master-arm` and pass the port it prints") from exc
        self._reset_state()
        self.downlink = DownlinkSender(self.lower, self.upper, self.force_feedback, self.downlink_hz)
        try:
            self.calibration = self._calibrate()
        except BaseException:
            self.disconnect()
            raise
        self._channels = np.array(sorted({j.channel for j in self.calibration.joints if j.channel is not None}), int)
        self._connected_t = time.monotonic()
        self._fault = ""

    def _calibrate(self) -> Calibration:
        path = self.calibration_path
        template = None
        if path is not None and path.exists():
            template = Calibration.load(path, self.joint_names)
            if not self.recalibrate:
                return template
        samples = self._sample_still_arm()
        cal = capture(samples, self.joint_names, self.home, self.max_spread_counts, template)
        if path is not None:
            cal.save(path)
        return cal

    def _sample_still_arm(self) -> np.ndarray:
        """Counts (m, 7) of every fully valid frame during ``calibration_s`` (waits up to ``connect_timeout_s``)."""
        rows: list[np.ndarray] = []
        start = time.monotonic()
        first = None
        while time.monotonic() - start < self.connect_timeout_s:
            for frame in self._read_frames():
                self._accept(frame, time.monotonic())
                if all(encoder_error(w) == "" for w in frame.words):
                    rows.append(np.array([word_angle_counts(w) for w in frame.words], dtype=float))
                    first = first if first is not None else time.monotonic()
            if first is not None and time.monotonic() - first >= self.calibration_s and len(rows) >= 10:
                return np.array(rows)  # (m, 7)
            time.sleep(0.002)
        raise DriverError(f"master arm on {self.port}: {len(rows)} fully valid frames in {self.connect_timeout_s:g} s, "
                          f"need 10 over {self.calibration_s:g} s to calibrate (errors so far: {self.counters()}). "
                          "Check the baud rate, the encoders' wiring and magnets")

    def disconnect(self) -> None:
        if self._serial is not None:
            if self.calibration is not None:
                self.downlink.off(self._serial, time.monotonic())
            self._serial.close()
            self._serial = None
        self._fault = "not connected"

    # -- input --------------------------------------------------------------------------------------------
    def _read_frames(self) -> list[Frame]:
        """Every well-formed, in-sequence frame received since the last call (errors are counted)."""
        assert self._serial is not None
        try:
            data = self._serial.read(READ_CHUNK_BYTES)
        except (serial.SerialException, OSError) as exc:
            self._counts["link_errors"] += 1
            self._link_error = f"serial link lost: {exc}"
            return []
        self._counts["bytes"] += len(data)
        frames = []
        before = self._deframer.overflow_bytes
        for block in self._deframer.feed(data):
            try:
                frame = decode_frame(block)
            except FrameError as exc:
                self._counts[f"bad_{exc.kind}"] += 1
                continue
            if self._check_sequence(frame):
                frames.append(frame)
        self._counts["garbage_bytes"] += self._deframer.overflow_bytes - before
        return frames

    def _check_sequence(self, frame: Frame) -> bool:
        last = self._last
        if last is not None:
            delta = (frame.seq - last.seq) % 65536
            if delta == 0:
                self._counts["seq_duplicates"] += 1
                return False
            if delta > MAX_SEQ_GAP and not self._confirms_jump(frame):
                self._counts["seq_jumps"] += 1  # one frame off the sequence is not trusted (a glitch or forged)
                self._jump = frame
                return False
            self._jump = None
            if delta <= MAX_SEQ_GAP:
                self._counts["seq_lost_frames"] += delta - 1
                dt_us = (frame.timestamp_us - last.timestamp_us) % (1 << 32)
                self._frame_dt_s += 0.1 * (dt_us / delta * 1e-6 - self._frame_dt_s)  # EWMA of the frame period
                self._mcu_s += dt_us * 1e-6
            else:
                self._counts["seq_resets"] += 1  # the microcontroller restarted: its clock did too
                self._offset_s = None
        self._last = frame
        self._counts["frames_ok"] += 1
        return True

    def _confirms_jump(self, frame: Frame) -> bool:
        """True when ``frame`` continues the sequence of the last out-of-sequence frame (a real restart)."""
        jump = self._jump
        return jump is not None and 0 < (frame.seq - jump.seq) % 65536 <= MAX_SEQ_GAP

    def _accept(self, frame: Frame, t: float) -> None:
        valid = np.zeros(N_ENCODERS, dtype=bool)
        for channel, word in enumerate(frame.words):
            error = encoder_error(word)
            if error:
                self._counts[f"invalid_{error}"] += 1
                self._counts[f"invalid_encoder_{channel}"] += 1
            else:
                self._angles[channel] = word_angle_counts(word)
                self._valid_t[channel] = t
                valid[channel] = True
        # buttons ride in the same frame as the encoder words: a frame whose used words are all invalid is not
        # trusted for the dead-man either (one bad word holds only its joint; before calibration every channel counts)
        used = self._channels if self._channels.size else np.arange(N_ENCODERS)
        self._buttons_valid = bool(np.any(valid[used]))
        if not self._buttons_valid:
            self._counts["untrusted_buttons"] += 1
        self._frame_t = t
        # Arrival estimate: frames that sat in OS buffers show a larger (read - mcu) gap than the fastest one did.
        gap = t - self._mcu_s
        if self._offset_s is None:
            self._offset_s = gap
        self._offset_s = min(self._offset_s + CLOCK_DRIFT * (t - self._offset_t), gap)
        self._offset_t = t
        self._arrival_t = self._mcu_s + self._offset_s

    def _watchdog(self, t: float) -> str:
        """Why the input is not trustworthy at monotonic time ``t`` [s] ("" when it is)."""
        if self._link_error:
            return self._link_error
        limit, since = self.stale_after_s, self._connected_t  # the watchdog starts counting at connect
        silence = t - max(self._frame_t, since)
        if silence > limit:
            return f"no valid frame for {1e3 * silence:.0f} ms (watchdog {1e3 * limit:.0f} ms)"
        for c in self._channels:
            invalid = t - max(self._valid_t[c], since)
            if invalid > limit:
                return f"encoder {c} invalid for {1e3 * invalid:.0f} ms (watchdog {1e3 * limit:.0f} ms)"
        return ""

    def poll(self, now_s: float, obs: Observation | None) -> OperatorCommand | None:
        if self._serial is None or self.calibration is None:
            return None
        t = time.monotonic()
        for frame in self._read_frames():
            self._accept(frame, t)
        fault = self._watchdog(time.monotonic())
        if fault and not self._fault:
            self._counts["watchdog_trips"] += 1
        self._fault = fault
        if fault or self._last is None or not np.all(np.isfinite(self._valid_t[self._channels])):  # not all read yet
            self._armed = False
            return stop_command(now_s)
        if not self._buttons_valid:  # hold still on a frame with invalid encoder words; the press stays armed
            return stop_command(now_s)
        actuate = self._last.actuate
        self._armed = self._armed or not actuate  # a fresh press is needed after connect or a fault
        enable = actuate and self._armed
        targets = self.clutch.targets(np.clip(self.calibration.targets(self._angles), self.lower, self.upper),
                                      self._last.buttons)  # (n,) [rad], frozen while the clutch is held
        gripper = (Gripper.OPEN if self._last.tool else Gripper.CLOSE) if enable and not self.clutch.held \
            else Gripper.HOLD
        stamp = now_s - (time.monotonic() - self._arrival_t)
        return OperatorCommand(timestamp_s=stamp, enable=enable, mode=Mode.JOINT_POSITION,
                               joint_targets=tuple(targets), gripper=gripper, source=self.name)

    # -- downlink -----------------------------------------------------------------------------------------
    def send_feedback(self, feedback: Feedback) -> None:
        """LEDs, flags and force feedback down the serial line, rate-limited (see the module docstring)."""
        if self._serial is None or self.calibration is None:
            return
        t = time.monotonic()
        if not self.downlink.writer.due(t):
            return
        enabled = (not self._fault and self._armed and self._buttons_valid and self._last is not None
                   and self._last.actuate and not self.clutch.held)  # clutched: the master moves freely
        # (n,) [rad], not clipped: the wall grows past the limit; shifted by the clutch's master-to-slave offset
        q_master = self.calibration.targets(self._angles) + self.clutch.offset
        self.downlink.send(self._serial, feedback, self.calibration, q_master, enabled, t)

    def feedback_state(self) -> dict[str, float]:
        """The last downlink frame: light codes, LED RGB, flags, force feedback on, torque [N m] per channel."""
        return self.downlink.state()

    # -- status -------------------------------------------------------------------------------------------
    @property
    def health(self) -> Health:
        if self._serial is None:
            return Health(HealthState.DISCONNECTED, f"master arm on {self.port} not connected")
        if self._fault:
            return Health(HealthState.FAULT, f"master arm: {self._fault}")
        rate = 1.0 / self._frame_dt_s if self._frame_dt_s > 0 else 0.0
        state = "actuated" if self._armed and self._last is not None and self._last.actuate else "dead-man released"
        return Health(HealthState.OK, f"master arm {rate:.0f} Hz, {state}")

    def counters(self) -> dict[str, int]:
        """Validation counters since connect: frames_ok, bad_cobs/length/crc/version, seq_*, invalid_*, ...;
        downlink_frames, downlink_dropped (the port had no room), downlink_error_*."""
        return {**self._counts, **self.downlink.writer.counts}

    def raw_state(self) -> dict[str, float]:
        """Raw inputs for the recording: counts per encoder, frame period [s], sequence, buttons."""
        state = {f"encoder_{c}_counts": float(v) for c, v in enumerate(self._angles)}
        state["frame_period_s"] = self._frame_dt_s
        state["input_age_s"] = time.monotonic() - self._arrival_t
        if self._last is not None:
            state.update(seq=float(self._last.seq), mcu_time_s=self._last.timestamp_us * 1e-6,
                         actuate=float(self._last.actuate), tool=float(self._last.tool))
        return state

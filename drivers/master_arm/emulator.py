"""Master-arm device emulator: ``python main.py emulate master-arm [--port PORT] [--script NAME] [--fault SPEC]``.

Streams protocol frames (see :mod:`drivers.master_arm.protocol`) from a scripted joint motion (or the
keyboard) into a pseudo-terminal it opens (or a given serial port) and prints the port to pass to
``--master-port``. Fault SPEC is ``KIND[:ARG][@START[+DURATION]]`` (times [s] since start; default always):
``crc``, ``flip``, ``garbage``, ``drop`` (ARG: probability per frame, default 1), ``cof``, ``parity`` (ARG: the
encoder index, required) and ``stall`` (send nothing). Example: ``--fault crc:0.1 --fault cof:3@2+1``.

It also reads the host's downlink (:mod:`drivers.master_arm.downlink`) as the microcontroller would and prints
what the device shows (LEDs, flags, force per channel) whenever it changes; ``--script keyboard`` feels the
force commands as resistance (:class:`~drivers.master_arm.scripts.KeyboardArm`).
"""

from __future__ import annotations

import argparse
import math
import os
import select
import sys
import termios
import threading
import time
import tty
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from app.core.errors import ConfigError
from drivers.master_arm.faults import FAULT_KINDS, FaultSpec, apply_faults, parse_fault
from drivers.master_arm.monitor import DownlinkMonitor, describe
from drivers.master_arm.protocol import COUNTS_PER_TURN, N_ENCODERS, Frame, make_word
from drivers.master_arm.scripts import KEYS_HELP, SCRIPTS, KeyboardArm, Pose


@dataclass
class MasterArmEmulator:
    """Frame generator: the wire bytes for script time ``t`` [s], with the raw offsets and faults applied.

    Args:
        script: (t [s], hold_s) -> (angles [rad] (7,), buttons).
        faults: injected faults.
        offsets_counts: raw encoder reading at the zero pose [counts] (7,), as a real arm's magnets would give.
        noise_counts: peak LSB jitter [counts] added to every reading (the seed saw about 1-2 counts).
        hold_s: still time [s] the scripts give calibration.
        seed: RNG seed for noise and probabilistic faults.
    """

    script: Callable[[float, float], Pose]
    faults: tuple[FaultSpec, ...] = ()
    offsets_counts: tuple[int, ...] = (512, 100, 900, 37, 700, 260, 1000)
    noise_counts: int = 1
    hold_s: float = 1.0
    seed: int = 0

    def __post_init__(self) -> None:
        self._rng = np.random.default_rng(self.seed)
        self.seq = 0

    def frame(self, t_s: float) -> Frame:
        """The clean frame for time ``t_s`` [s] (advances the sequence number)."""
        angles, buttons = self.script(t_s, self.hold_s)
        counts = np.round(np.asarray(self.offsets_counts) + angles / (2 * math.pi) * COUNTS_PER_TURN)
        if self.noise_counts:
            counts += self._rng.integers(-self.noise_counts, self.noise_counts + 1, N_ENCODERS)
        frame = Frame(seq=self.seq, timestamp_us=int(t_s * 1e6), words=tuple(make_word(int(c)) for c in counts),
                      buttons=buttons)
        self.seq = (self.seq + 1) % 65536
        return frame

    def wire_bytes(self, t_s: float) -> bytes:
        """What goes on the wire for time ``t_s`` [s] (b"" for a dropped frame or a stalled link)."""
        return apply_faults(self.frame(t_s), t_s, self.faults, self._rng)


class PtyPort:
    """A raw pseudo-terminal pair: the emulator writes the master end, the driver opens :attr:`name`."""

    def __init__(self) -> None:
        self._master, self._slave = os.openpty()
        tty.setraw(self._master)
        tty.setraw(self._slave)
        os.set_blocking(self._master, False)
        self.name = os.ttyname(self._slave)

    def write(self, data: bytes) -> bool:
        """Send ``data``; False when it was lost because nobody reads and the pty buffer is full."""
        try:
            os.write(self._master, data)
        except BlockingIOError:
            return False
        return True

    def read(self) -> bytes:
        """What the driver wrote to its end (the downlink) since the last read; b"" when nothing (never blocks)."""
        try:
            return os.read(self._master, 4096)
        except OSError:  # BlockingIOError: nothing written; EIO: the driver's end is closed
            return b""

    def wait_readable(self, timeout_s: float) -> bool:
        """Wait until written bytes can be read at the driver's end (at most ``timeout_s`` [s])."""
        return bool(select.select([self._slave], [], [], timeout_s)[0])

    def close(self) -> None:
        """Close both ends (a driver still reading then sees a hang-up)."""
        for fd in (self._master, self._slave):
            os.close(fd)


class SerialOut:
    """A real serial port (or pyserial URL) to stream into, e.g. a USB-serial adapter looped to the host."""

    def __init__(self, port: str, baud: int) -> None:
        import serial

        self._timeout = serial.SerialTimeoutException
        self._link = serial.serial_for_url(port, baudrate=baud, timeout=0, write_timeout=0)
        self._errors = (serial.SerialException, OSError)
        self.name = port

    def write(self, data: bytes) -> bool:
        """Send ``data``; False when the output buffer is full and it was lost."""
        try:
            self._link.write(data)
        except self._timeout:
            return False
        return True

    def read(self) -> bytes:
        """The downlink bytes received since the last read (never blocks)."""
        try:
            return bytes(self._link.read(4096))
        except self._errors:
            return b""

    def close(self) -> None:
        self._link.close()


MAX_RATE_HZ = 2000.0  # frames per second the emulator streams at most (the firmware sends 200)


class Streamer:
    """Streams ``emulator`` frames into ``out`` at ``rate_hz`` from a background thread (start/stop), and feeds
    the downlink it reads back into ``monitor``."""

    def __init__(self, emulator: MasterArmEmulator, out: PtyPort | SerialOut, rate_hz: float = 200.0,
                 monitor: DownlinkMonitor | None = None) -> None:
        self.emulator, self.out, self.rate_hz = emulator, out, rate_hz
        self.monitor = monitor
        self.frames = self.lost = 0  # frames: the schedule's position; sent: frames actually written
        self.sent = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="master-arm-emulator", daemon=True)
        self._start = time.monotonic()

    def _run(self) -> None:
        while not self._stop.is_set():
            if self.monitor is not None:
                self.monitor.feed(self.out.read())
            wait = self._start + self.frames / self.rate_hz - time.monotonic()
            if wait > 0:
                self._stop.wait(wait)
                continue
            self.lost += not self.out.write(self.emulator.wire_bytes(time.monotonic() - self._start))
            self.frames += 1
            self.sent += 1
            if wait < -0.1:  # fell behind (suspended?): resume the schedule instead of bursting frames
                self.frames = int((time.monotonic() - self._start) * self.rate_hz) + 1

    def start(self) -> Streamer:
        """Start streaming (script time 0 is now)."""
        self._start = time.monotonic()
        self._thread.start()
        return self

    @property
    def elapsed_s(self) -> float:
        """Script time [s] since :meth:`start`."""
        return time.monotonic() - self._start

    def stop(self) -> None:
        """Stop streaming and wait for the thread."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=1.0)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="main.py emulate master-arm",
        description="Stream master-arm frames into a pseudo-terminal (or --port) for --driver master_arm.",
        epilog="fault kinds: " + "; ".join(f"{k}: {v}" for k, v in FAULT_KINDS.items()))
    parser.add_argument("--port", help="serial port to write to (default: open a pseudo-terminal and print it)")
    parser.add_argument("--script", default="wave", choices=[*SCRIPTS, "keyboard"], help="joint motion source")
    parser.add_argument("--fault", action="append", default=[], metavar="SPEC",
                        help=f"inject a fault, KIND[:ARG][@START[+DURATION]]; KIND one of {', '.join(FAULT_KINDS)}")
    parser.add_argument("--baud", type=int, default=115200, help="serial rate [bit/s] with --port (default 115200)")
    parser.add_argument("--rate", type=float, default=200.0, help="frames per second [Hz] (default 200)")
    parser.add_argument("--hold", type=float, default=10.0,
                        help="still time [s] at the zero pose, dead-man released, before the script moves (default 10: "
                             "start the simulator within it so calibration sees a still arm)")
    parser.add_argument("--noise", type=int, default=1, help="encoder LSB jitter [counts] (default 1)")
    parser.add_argument("--duration", type=float, default=None, help="stop after this many seconds [s]")
    parser.add_argument("--seed", type=int, default=0, help="RNG seed for noise and random faults")
    return parser


def main(argv: list[str]) -> int:
    """Run the emulator until --duration passes, q is pressed (keyboard) or Ctrl-C; returns the exit code."""
    args = build_parser().parse_args(argv)
    try:
        faults = tuple(parse_fault(spec) for spec in args.fault)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    problems = [f"--rate must be a number of frames per second in (0, {MAX_RATE_HZ:g}] [Hz], got {args.rate:g}"
                * (not 0 < args.rate <= MAX_RATE_HZ),
                f"--duration must be a finite number of seconds > 0, got {args.duration:g}"
                * (args.duration is not None and not 0 < args.duration < math.inf),
                f"--hold must be a finite number of seconds >= 0, got {args.hold:g}" * (not 0 <= args.hold < math.inf),
                f"--noise must be a count >= 0, got {args.noise}" * (args.noise < 0)]
    if any(problems):
        print(f"error: {next(p for p in problems if p)}", file=sys.stderr)
        return 2
    monitor = DownlinkMonitor()
    keyboard = KeyboardArm(resistance=monitor.fractions) if args.script == "keyboard" else None
    emulator = MasterArmEmulator(keyboard or SCRIPTS[args.script], faults, noise_counts=args.noise,
                                 hold_s=args.hold, seed=args.seed)
    try:
        out = PtyPort() if args.port is None else SerialOut(args.port, args.baud)
    except (OSError, ValueError) as exc:  # serial.SerialException is an OSError
        print(f"error: cannot open --port {args.port}: {exc}; pass a serial device or omit --port for a "
              "pseudo-terminal", file=sys.stderr)
        return 2
    print(f"master-arm emulator: {args.rate:g} Hz on {out.name}; connect with --driver master_arm "
          f"--master-port {out.name}", flush=True)
    streamer = Streamer(emulator, out, args.rate, monitor).start()
    old_tty = None
    if keyboard is not None:
        print(KEYS_HELP, flush=True)
        if sys.stdin.isatty():
            old_tty = termios.tcgetattr(sys.stdin)
            tty.setcbreak(sys.stdin)
    start, reading = time.monotonic(), keyboard is not None
    shown, shown_t, lights = "", -math.inf, None
    try:
        while args.duration is None or time.monotonic() - start < args.duration:
            now = time.monotonic()  # a change of lights or flags prints at once, of forces at most twice a second
            for frame in monitor.take():
                text, key = describe(frame), (frame.interface, frame.manipulator, frame.flags)
                if text != shown and (key != lights or now - shown_t >= 0.5):
                    shown, shown_t, lights = text, now, key
                    print(f"downlink: {text}", flush=True)
            left = 0.1 if args.duration is None else min(0.1, start + args.duration - time.monotonic())
            if reading and select.select([sys.stdin], [], [], max(left, 0.0))[0]:
                char = sys.stdin.read(1)
                reading = char != ""  # end of input: keep streaming the last pose
                keyboard.key(char)
                if keyboard.quit:
                    break
            elif not reading:
                time.sleep(max(left, 0.0))
    except KeyboardInterrupt:
        pass
    finally:
        streamer.stop()
        if old_tty is not None:
            termios.tcsetattr(sys.stdin, termios.TCSADRAIN, old_tty)
        out.close()
    print(f"master-arm emulator: {streamer.sent} frames sent, {streamer.lost} lost in a full output buffer; "
          f"downlink: {dict(monitor.counts) or 'nothing received'}", flush=True)
    return 0

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

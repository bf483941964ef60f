"""Phone emulator: ``python main.py emulate phone --to HOST:PORT [--format F] [--sensors A,B] [--script NAME]``.

Sends the readings of a scripted (or keyboard-driven) phone as the project's packets, or byte for byte as
SensaGram or Sensorstream IMU+GPS (layout v1 or v2) would send them (:mod:`drivers.phone.app_streams`;
these carry no buttons), over UDP to HOST:PORT. It prints the status datagrams the driver sends back
(:mod:`drivers.phone.downlink`, read by :mod:`drivers.phone.status_listener`, checked against ``--pair-key``)
whenever what they show changes, and every vibrate request, as a phone app would show and buzz them.
"""

from __future__ import annotations

import argparse
import math
import select
import socket
import sys
import termios
import time
import tty
from collections.abc import Callable

from app.core.errors import ConfigError
from drivers.phone.app_streams import DEFAULT_SENSORS, SENSORS, AppStream
from drivers.phone.orientation import gravity_from_orientation, matrix_from_orientation, quaternion_from_matrix
from drivers.phone.packets import encode_project
from drivers.phone.scripts import KEYS_HELP, SCRIPTS, KeyboardPhone, PhonePose
from drivers.phone.status_listener import StatusListener, describe_status

__all__ = ["FORMATS", "PhonePose", "build_parser", "datagrams", "main"]


def datagrams(pose: PhonePose, fmt: str, seq: int, t_s: float, key: bytes | None) -> list[bytes]:
    """The datagrams that carry ``pose`` in format ``fmt`` (see :data:`FORMATS`; apps with their default
    sensors, as one sample without a previous one)."""
    if fmt == "project":
        gravity = tuple(gravity_from_orientation(pose.azimuth, pose.pitch, pose.roll))
        rotation = quaternion_from_matrix(matrix_from_orientation(pose.azimuth, pose.pitch, pose.roll))
        return [encode_project(seq, t_s, gravity, rotation, pose.buttons, key)]
    return AppStream(fmt).datagrams(pose, t_s)


FORMATS = ("project", *SENSORS)
MAX_RATE_HZ = 1000.0  # Android's fastest sensor rates are a few hundred Hz


def _address(text: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not port.isdigit() or not 0 < int(port) < 65536:
        raise argparse.ArgumentTypeError(f"expected HOST:PORT with PORT in 1..65535, got {text!r}")
    return host.strip("[]") or "127.0.0.1", int(port)


def _port(text: str) -> int:
    if not text.isdigit() or not 0 <= int(text) <= 65535:
        raise argparse.ArgumentTypeError(f"expected a UDP port in 0..65535 (0: any), got {text!r}")
    return int(text)


def _positive(what: str, unit: str, upper: float = math.inf) -> Callable[[str], float]:
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not 0 < value <= upper or math.isinf(value):
            limit = f" and at most {upper:g}" if upper < math.inf else ""
            raise argparse.ArgumentTypeError(f"{what} must be a finite number > 0{limit} [{unit}], got {text!r}")
        return value
    return parse


def _sensors(text: str) -> tuple[str, ...]:
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if not names:
        raise argparse.ArgumentTypeError("give at least one sensor, e.g. gravity,rotation_vector")
    return names


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="main.py emulate phone",
                                     description="Send phone packets over UDP to a --driver phone session.")
    parser.add_argument("--to", type=_address, required=True, metavar="HOST:PORT", help="where the driver listens")
    parser.add_argument("--format", default="project", choices=FORMATS,
                        help="packet format (default project; sensorstream is layout v1)")
    parser.add_argument("--sensors", type=_sensors, default=DEFAULT_SENSORS, metavar="A,B",
                        help="app formats: sensors ticked in the app (default gravity,rotation_vector; "
                             "sensagram: also accelerometer, gps; sensorstream: also orientation, "
                             "linear_acceleration, pressure, battery, gps)")
    parser.add_argument("--script", default="point", choices=[*SCRIPTS, "keyboard"], help="phone motion source")
    parser.add_argument("--rate", type=_positive("--rate", "Hz", MAX_RATE_HZ), default=50.0,
                        help=f"samples per second [Hz] (default 50, at most {MAX_RATE_HZ:g})")
    parser.add_argument("--pair-key", default=None, metavar="KEY", help="sign packets with HMAC-SHA256(KEY)")
    parser.add_argument("--from-port", type=_port, default=0, metavar="N", help="source UDP port (default: any)")
    parser.add_argument("--duration", type=_positive("--duration", "s"), default=None,
                        help="stop after this many seconds [s]")
    return parser


def _checked(parser: argparse.ArgumentParser, args: argparse.Namespace) -> AppStream | None:
    """The app stream for ``args`` (None: project format); argparse errors for combinations that cannot work."""
    if args.pair_key is not None and (args.format != "project" or len(args.pair_key.encode("utf-8")) < 8):
        parser.error("--pair-key needs --format project (the apps cannot sign) and at least 8 bytes")
    if args.format == "project":
        return None
    try:
        return AppStream(args.format, args.sensors)
    except ConfigError as exc:
        parser.error(f"--sensors: {exc}")
    return None


def main(argv: list[str]) -> int:
    """Send packets until --duration passes, x is pressed (keyboard) or Ctrl-C; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    app = _checked(parser, args)
    key = None if args.pair_key is None else args.pair_key.encode("utf-8")
    keyboard = KeyboardPhone() if args.script == "keyboard" else None
    script = keyboard or SCRIPTS[args.script]
    family = socket.AF_INET6 if ":" in args.to[0] else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_DGRAM)
    try:
        sock.bind(("::" if family == socket.AF_INET6 else "0.0.0.0", args.from_port))
    except OSError as exc:
        sock.close()
        print(f"phone emulator: cannot send from UDP port {args.from_port}: {exc}; choose another --from-port "
              "(or 0 for any)", file=sys.stderr)
        return 1
    print(f"phone emulator: {args.format} packets at {args.rate:g} Hz from port {sock.getsockname()[1]} to "
          f"{args.to[0]}:{args.to[1]}", flush=True)
    if app is not None:
        print(f"phone emulator: {args.format} sends no buttons; hold the console keys (SPACE dead-man, UP "
              "forward, ...) in the simulator's window", flush=True)
    if keyboard is not None:
        print(KEYS_HELP, flush=True)
    old_tty = termios.tcgetattr(sys.stdin) if keyboard and sys.stdin.isatty() else None
    if old_tty is not None:
        tty.setcbreak(sys.stdin)
    seq = int(time.time() * 1000)  # rises across restarts, so a paired driver keeps accepting
    start, tick, sent, reading = time.monotonic(), 0, 0, keyboard is not None
    listener, shown = StatusListener(sock, key), ""
    try:
        while args.duration is None or time.monotonic() - start < args.duration:
            for status in listener.drain():
                line = describe_status(status)
                if line != shown or status.vibrate_ms:
                    print(f"status: {line}", flush=True)
                    shown = line
            wait = start + tick / args.rate - time.monotonic()
            if wait <= 0:
                t_s = time.monotonic() - start
                pose = script(t_s)
                packets = datagrams(pose, "project", seq + tick, t_s, key) if app is None else app.datagrams(pose, t_s)
                for datagram in packets:
                    sock.sendto(datagram, args.to)
                    sent += 1
                tick += 1
            elif reading and select.select([sys.stdin], [], [], wait)[0]:
                char = sys.stdin.read(1)
                reading = char != ""
                keyboard.key(char)
                if keyboard.quit:
                    break
            else:
                time.sleep(wait)
    except KeyboardInterrupt:
        pass
    except OSError as exc:
        print(f"phone emulator: cannot send to {args.to[0]}:{args.to[1]}: {exc}", file=sys.stderr)
        return 1
    finally:
        if old_tty is not None:
            termios.tcsetattr(sys.stdin, termios.TCSADRAIN, old_tty)
        sock.close()
    print(f"phone emulator: sent {tick} samples ({sent} datagrams) in {time.monotonic() - start:.1f} s; received "
          f"{listener.accepted} status datagrams ({listener.rejected} rejected)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

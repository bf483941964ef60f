"""Faults the master-arm emulator injects, parsed from ``KIND[:ARG][@START[+DURATION]]`` (times [s])."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace

import numpy as np

from app.core.errors import ConfigError
from drivers.master_arm.protocol import COF, N_ENCODERS, Frame, cobs_encode, encode_payload

FAULT_KINDS: dict[str, str] = {
    "crc": "corrupt the CRC (ARG: probability per frame, default 1)",
    "flip": "flip one random bit of the encoded frame (ARG: probability)",
    "garbage": "send 1-32 random bytes before the frame (ARG: probability)",
    "drop": "do not send the frame (ARG: probability)",
    "cof": "set COF (CORDIC overflow) on encoder ARG (0-6)",
    "parity": "break the parity of encoder ARG's word (0-6)",
    "stall": "send nothing (a stalled link)",
}
PER_ENCODER = ("cof", "parity")
_SPEC = re.compile(r"^(?P<kind>[a-z]+)(?::(?P<arg>[0-9.]+))?(?:@(?P<start>[0-9.]+)(?:\+(?P<dur>[0-9.]+))?)?$")


@dataclass(frozen=True)
class FaultSpec:
    """One injected fault: ``kind``, its argument (probability or encoder index), active window [s]."""

    kind: str
    arg: float = 1.0
    start_s: float = 0.0
    duration_s: float = math.inf

    def active(self, t_s: float) -> bool:
        """Whether the fault applies at emulator time ``t_s`` [s]."""
        return self.start_s <= t_s < self.start_s + self.duration_s


def parse_fault(spec: str) -> FaultSpec:
    """Parse ``KIND[:ARG][@START[+DURATION]]``; ConfigError lists the kinds and the syntax."""
    match = _SPEC.match(spec.strip())
    kinds = ", ".join(FAULT_KINDS)
    if match is None or match["kind"] not in FAULT_KINDS:
        raise ConfigError(f"bad --fault {spec!r}: use KIND[:ARG][@START[+DURATION]] with KIND one of {kinds}")
    try:
        fault = FaultSpec(match["kind"])
        if match["arg"] is not None:
            fault = replace(fault, arg=float(match["arg"]))
        if match["start"] is not None:
            fault = replace(fault, start_s=float(match["start"]))
        if match["dur"] is not None:
            fault = replace(fault, duration_s=float(match["dur"]))
    except ValueError as exc:
        raise ConfigError(f"bad --fault {spec!r}: {exc}") from exc
    if fault.kind in PER_ENCODER:
        if match["arg"] is None or not fault.arg.is_integer() or not 0 <= fault.arg < N_ENCODERS:
            raise ConfigError(f"--fault {fault.kind} needs the encoder index 0-{N_ENCODERS - 1}, e.g. {fault.kind}:3")
    elif not 0.0 <= fault.arg <= 1.0:
        raise ConfigError(f"--fault {fault.kind}: ARG is a probability in [0, 1], got {fault.arg:g}")
    return fault


def apply_faults(frame: Frame, t_s: float, faults: tuple[FaultSpec, ...], rng: np.random.Generator) -> bytes:
    """The wire bytes of ``frame`` at time ``t_s`` [s] with every active fault applied."""
    active = [f for f in faults if f.active(t_s)]

    def hit(kind: str) -> bool:
        return any(f.kind == kind and rng.random() < f.arg for f in active)

    if any(f.kind == "stall" for f in active) or hit("drop"):
        return b""
    words = list(frame.words)
    for f in active:
        if f.kind == "cof":  # a well-formed word (parity kept even) that reports a CORDIC overflow
            w = (words[int(f.arg)] | COF) & ~1
            words[int(f.arg)] = w | (w.bit_count() % 2)
        elif f.kind == "parity":
            words[int(f.arg)] ^= 1
    payload = bytearray(encode_payload(replace(frame, words=tuple(words))))
    if hit("crc"):
        payload[-1] ^= 0x5A
    encoded = bytearray(cobs_encode(bytes(payload)))
    if hit("flip"):
        bit = int(rng.integers(len(encoded) * 8))
        encoded[bit // 8] ^= 1 << (bit % 8)
    garbage = rng.integers(0, 256, int(rng.integers(1, 33)), dtype=np.uint8).tobytes() if hit("garbage") else b""
    return garbage + b"\x00" + bytes(encoded) + b"\x00"

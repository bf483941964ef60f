"""The master arm's serial wire protocol: COBS framing, CRC-16/CCITT-FALSE, AS5040 encoder words.

A frame on the wire is ``0x00 COBS(payload) 0x00``: the sender emits a leading delimiter so the host resyncs
after garbage. The payload is 24 bytes, every multi-byte field little-endian:

====== ====== ===================================================================================
offset  size  field
====== ====== ===================================================================================
0       1     protocol version (:data:`VERSION`)
1       2     sequence number, +1 per frame, wraps 65535 -> 0
3       4     microcontroller timestamp [us], wraps
7       14    seven raw 16-bit AS5040 words, joint 0 (shoulder) first
21      1     buttons: bit 0 actuation / dead-man, bit 1 tool (open while held); bits 2-7 zero
22      2     CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no xor-out) of bytes 0..21
====== ====== ===================================================================================

AS5040 word (as shifted out over SPI, MSB first): bits 15..6 angle D9..D0 (1024 counts per turn), bit 5 OCF,
bit 4 COF, bit 3 LIN, bit 2 MagINC, bit 1 MagDEC, bit 0 even parity over the whole word. A reading is valid
only when OCF = 1, COF = 0, LIN = 0, the word has even parity and MagINC and MagDEC are not both 1.
"""

from __future__ import annotations

import binascii
import struct
from dataclasses import dataclass

VERSION = 1
N_ENCODERS = 7
COUNTS_PER_TURN = 1024
PAYLOAD_FORMAT = "<BHI7HBH"  # version, seq, timestamp_us, 7 words, buttons, crc
PAYLOAD_SIZE = struct.calcsize(PAYLOAD_FORMAT)  # 24 bytes
MAX_ENCODED_SIZE = PAYLOAD_SIZE + PAYLOAD_SIZE // 254 + 1  # COBS worst case
BUTTON_ACTUATE = 0x01
BUTTON_TOOL = 0x02

OCF, COF, LIN, MAG_INC, MAG_DEC = 0x20, 0x10, 0x08, 0x04, 0x02


class FrameError(ValueError):
    """A frame the host must drop; ``kind`` names the counter it increments (cobs, length, crc, version)."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE of ``data`` (check value: b"123456789" -> 0x29B1)."""
    return binascii.crc_hqx(data, 0xFFFF)


def cobs_encode(data: bytes) -> bytes:
    """Consistent Overhead Byte Stuffing: ``data`` re-coded without any 0x00 byte (delimiter not included)."""
    out = bytearray()
    block = bytearray()
    for byte in data:
        if byte == 0:
            out.append(len(block) + 1)
            out += block
            block.clear()
        else:
            block.append(byte)
            if len(block) == 254:
                out.append(255)
                out += block
                block.clear()
    out.append(len(block) + 1)
    out += block
    return bytes(out)


def cobs_decode(data: bytes) -> bytes:
    """Inverse of :func:`cobs_encode`; raises FrameError("cobs") on a malformed block."""
    out = bytearray()
    i, n = 0, len(data)
    if n == 0:
        raise FrameError("cobs", "empty COBS block")
    while i < n:
        code = data[i]
        if code == 0:
            raise FrameError("cobs", f"zero byte inside a COBS block at offset {i}")
        end = i + code
        if end > n:
            raise FrameError("cobs", f"COBS block at offset {i} runs {end - n} bytes past the frame end")
        block = data[i + 1 : end]
        if 0 in block:
            raise FrameError("cobs", f"zero byte inside a COBS block starting at offset {i}")
        out += block
        i = end
        if code != 255 and i < n:
            out.append(0)
    return bytes(out)


def word_angle_counts(word: int) -> int:
    """The 10-bit angle D9..D0 of an AS5040 word [counts of 1/1024 turn]."""
    return (word >> 6) & 0x3FF


def word_error(word: int) -> str:
    """Why an AS5040 word is invalid ("" when it is a valid reading)."""
    if word.bit_count() % 2:
        return "parity"
    if not word & OCF:
        return "ocf"
    if word & COF:
        return "cof"
    if word & LIN:
        return "lin"
    if word & MAG_INC and word & MAG_DEC:
        return "magnet"
    return ""


def make_word(counts: int, *, ocf: bool = True, cof: bool = False, lin: bool = False, mag_inc: bool = False,
              mag_dec: bool = False, bad_parity: bool = False) -> int:
    """An AS5040 word for angle ``counts`` [1/1024 turn] with the given status bits and (even) parity."""
    word = (counts % COUNTS_PER_TURN) << 6
    word |= (OCF if ocf else 0) | (COF if cof else 0) | (LIN if lin else 0)
    word |= (MAG_INC if mag_inc else 0) | (MAG_DEC if mag_dec else 0)
    parity = word.bit_count() % 2
    return word | (parity ^ int(bad_parity))


@dataclass(frozen=True)
class Frame:
    """One decoded master-arm frame.

    Attributes:
        seq: sequence number (16 bit, wraps).
        timestamp_us: microcontroller clock [us] (32 bit, wraps).
        words: the seven raw AS5040 words, shape (7,).
        buttons: button bits (:data:`BUTTON_ACTUATE`, :data:`BUTTON_TOOL`).
        version: protocol version.
    """

    seq: int
    timestamp_us: int
    words: tuple[int, ...]
    buttons: int
    version: int = VERSION

    @property
    def actuate(self) -> bool:
        """The actuation (dead-man) button is held."""
        return bool(self.buttons & BUTTON_ACTUATE)

    @property
    def tool(self) -> bool:
        """The tool button is held."""
        return bool(self.buttons & BUTTON_TOOL)


def encode_payload(frame: Frame) -> bytes:
    """The 24-byte payload of ``frame``, CRC included."""
    body = struct.pack(PAYLOAD_FORMAT[:-1], frame.version, frame.seq & 0xFFFF, frame.timestamp_us & 0xFFFFFFFF,
                       *frame.words, frame.buttons & 0xFF)
    return body + struct.pack("<H", crc16(body))


def encode_frame(frame: Frame) -> bytes:
    """``frame`` as it goes on the wire: leading 0x00, COBS payload, trailing 0x00."""
    return b"\x00" + cobs_encode(encode_payload(frame)) + b"\x00"


def decode_payload(payload: bytes) -> Frame:
    """Parse a decoded payload; raises FrameError("length" | "crc" | "version")."""
    if len(payload) != PAYLOAD_SIZE:
        raise FrameError("length", f"payload has {len(payload)} bytes, expected {PAYLOAD_SIZE}")
    fields = struct.unpack(PAYLOAD_FORMAT, payload)
    crc = crc16(payload[:-2])
    if fields[-1] != crc:
        raise FrameError("crc", f"CRC mismatch: frame says 0x{fields[-1]:04X}, payload gives 0x{crc:04X}")
    if fields[0] != VERSION:
        raise FrameError("version", f"protocol version {fields[0]}, this host speaks {VERSION}")
    return Frame(seq=fields[1], timestamp_us=fields[2], words=tuple(fields[3:10]), buttons=fields[10],
                 version=fields[0])


def decode_frame(block: bytes) -> Frame:
    """Parse one COBS block (the bytes between two 0x00 delimiters)."""
    if len(block) > MAX_ENCODED_SIZE:
        raise FrameError("length", f"frame has {len(block)} encoded bytes, at most {MAX_ENCODED_SIZE} expected")
    return decode_payload(cobs_decode(block))


class Deframer:
    """Splits a byte stream on 0x00 into frames; bytes never followed by a delimiter are bounded and dropped.

    Args:
        max_encoded: the longest COBS block a frame can be (the uplink's by default).
    """

    def __init__(self, max_encoded: int = MAX_ENCODED_SIZE) -> None:
        self._pending = bytearray()
        self.overflow_bytes = 0
        self.max_encoded = max_encoded

    def feed(self, data: bytes) -> list[bytes]:
        """Add received bytes; returns the complete non-empty COBS blocks in arrival order."""
        self._pending += data
        *blocks, rest = bytes(self._pending).split(b"\x00")
        if len(rest) > self.max_encoded:  # garbage without a delimiter: keep only what could start a frame
            self.overflow_bytes += len(rest) - self.max_encoded
            rest = rest[-self.max_encoded:]
        self._pending = bytearray(rest)
        return [b for b in blocks if b]

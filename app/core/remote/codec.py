"""Byte-level primitives of the remote protocol: a writer and a strict reader of little-endian fields.

Every message starts with the 4-byte header ``b"HM"``, the protocol version (u8) and the message kind (u8), and
ends with a u32 CRC-32 (zlib/IEEE 802.3, as ``zlib.crc32``) of every byte before it. Between them:
``u8/u16/u32`` unsigned integers, ``f64`` IEEE-754 doubles, ``str`` = u16 byte length + UTF-8, ``vec`` = u8 count
(0xFF: absent) + that many f64. The reader raises :class:`ProtocolError` on anything else: a short or long payload,
a wrong header or checksum, a non-finite double where finiteness is required, invalid UTF-8.
"""

from __future__ import annotations

import math
import struct
import zlib

from app.core.errors import HmmError

MAGIC = b"HM"
VERSION = 1
ABSENT = 0xFF  # vec count meaning "no vector" (None)
MAX_STR = 4096  # [bytes] longest string field accepted

_U8, _U16, _U32, _F64 = struct.Struct("<B"), struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<d")
_HEADER = struct.Struct("<2sBB")


class ProtocolError(HmmError):
    """A remote-protocol message is malformed; the sender is out of date or the bytes are damaged (ignore it)."""


class Writer:
    """Appends fields to a message that starts with the header of ``kind``."""

    def __init__(self, kind: int) -> None:
        self._parts: list[bytes] = [_HEADER.pack(MAGIC, VERSION, kind)]

    def u8(self, value: int) -> Writer:
        self._parts.append(_U8.pack(value))
        return self

    def u16(self, value: int) -> Writer:
        self._parts.append(_U16.pack(value))
        return self

    def u32(self, value: int) -> Writer:
        self._parts.append(_U32.pack(value))
        return self

    def f64(self, value: float) -> Writer:
        self._parts.append(_F64.pack(value))
        return self

    def floats(self, values: tuple[float, ...] | list[float]) -> Writer:
        """A fixed number of f64 (the count is implied by the message layout)."""
        self._parts.append(struct.pack(f"<{len(values)}d", *values))
        return self

    def vec(self, values: tuple[float, ...] | None) -> Writer:
        if values is None:
            return self.u8(ABSENT)
        if len(values) >= ABSENT:
            raise ProtocolError(f"a vector field holds at most {ABSENT - 1} values, got {len(values)}")
        return self.u8(len(values)).floats(values)

    def str(self, text: str) -> Writer:
        data = text.encode("utf-8")
        if len(data) > MAX_STR:
            data = data[:MAX_STR].decode("utf-8", "ignore").encode("utf-8")
        return self.u16(len(data)).raw(data)

    def raw(self, data: bytes) -> Writer:
        self._parts.append(data)
        return self

    def bytes(self) -> bytes:
        body = b"".join(self._parts)
        return body + _U32.pack(zlib.crc32(body))


class Reader:
    """Reads the fields of one message of ``kind``; :meth:`end` checks nothing is left over."""

    def __init__(self, data: bytes | bytearray | memoryview, kind: int) -> None:
        data = bytes(data)
        if len(data) < _HEADER.size + _U32.size:
            raise ProtocolError(f"message of {len(data)} bytes is shorter than its header and checksum")
        self._data, self._pos = data[:-_U32.size], 0
        if zlib.crc32(self._data) != _U32.unpack_from(data, len(data) - _U32.size)[0]:
            raise ProtocolError("message checksum (CRC-32) does not match: the bytes are damaged")
        magic, version, found = self._take(_HEADER)
        if magic != MAGIC:
            raise ProtocolError(f"not a remote-protocol message (starts {magic!r}, expected {MAGIC!r})")
        if version != VERSION:
            raise ProtocolError(f"protocol version {version}, this side speaks {VERSION}; update the older side")
        if found != kind:
            raise ProtocolError(f"message kind {found} where kind {kind} was expected")

    def _take(self, fmt: struct.Struct) -> tuple:
        end = self._pos + fmt.size
        if end > len(self._data):
            raise ProtocolError(f"message truncated at byte {self._pos} of {len(self._data)}")
        values = fmt.unpack_from(self._data, self._pos)
        self._pos = end
        return values

    def u8(self) -> int:
        return self._take(_U8)[0]

    def u16(self) -> int:
        return self._take(_U16)[0]

    def u32(self) -> int:
        return self._take(_U32)[0]

    def f64(self, finite: bool = True) -> float:
        value = self._take(_F64)[0]
        if finite and not math.isfinite(value):
            raise ProtocolError(f"non-finite number {value!r} at byte {self._pos - 8}")
        return value

    def floats(self, count: int, finite: bool = True) -> tuple[float, ...]:
        values = self._take(struct.Struct(f"<{count}d"))
        if finite and not all(math.isfinite(v) for v in values):
            raise ProtocolError(f"non-finite number among {count} values ending at byte {self._pos}")
        return values

    def vec(self, finite: bool = True) -> tuple[float, ...] | None:
        count = self.u8()
        return None if count == ABSENT else self.floats(count, finite)

    def str(self) -> str:
        length = self.u16()
        if length > MAX_STR or self._pos + length > len(self._data):
            raise ProtocolError(f"string of {length} bytes at byte {self._pos} does not fit the message")
        data = self._data[self._pos:self._pos + length]
        self._pos += length
        try:
            return data.decode("utf-8")
        except UnicodeDecodeError:
            raise ProtocolError(f"string at byte {self._pos - length} is not UTF-8") from None

    def rest(self) -> bytes:
        data = self._data[self._pos:]
        self._pos = len(self._data)
        return data

    def choice(self, names: tuple[str, ...], what: str) -> str:
        """A u8 index into ``names``."""
        index = self.u8()
        if index >= len(names):
            raise ProtocolError(f"{what} index {index}; valid: 0..{len(names) - 1} ({', '.join(names)})")
        return names[index]

    def end(self) -> None:
        if self._pos != len(self._data):
            raise ProtocolError(f"{len(self._data) - self._pos} unexpected bytes after the message")

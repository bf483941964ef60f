"""Messages between the session and a render process over a socket pair: pickled objects, each behind an 8-byte
length, read without ever blocking the control loop on a half-sent message.

A frame with its raw RGB images (two 320x240 views: ~0.5 MB) does not fit a socket buffer, so it arrives in
pieces; the render process runs at idle priority and may be preempted between them. Reading with
``multiprocessing.connection.Connection`` would then block the loop until the render process is scheduled again
(ticks of 30-100 ms on a loaded machine). :class:`Wire` gathers whatever bytes have arrived and hands out a
message only once it is complete.
"""

from __future__ import annotations

import contextlib
import pickle
import select
import socket
import struct
import time

HEADER = struct.Struct("!Q")  # message length [bytes]
SEND_BUFFER_BYTES = 4 << 20  # asked of the kernel (capped by net.core.wmem_max) so a frame is sent in one go
READ_BYTES = 1 << 20  # largest single read


class WireClosed(EOFError):
    """The other end closed the socket."""


class Wire:
    """One end of the socket: :meth:`send` blocks until the message is written; :meth:`take` and :meth:`wait`
    return complete messages in order (``take`` never blocks)."""

    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock
        sock.setblocking(True)
        with contextlib.suppress(OSError):  # else the kernel's default: messages still arrive whole, in more pieces
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, SEND_BUFFER_BYTES)
        self._buffer = bytearray()
        self._closed = False

    def send(self, message: object) -> None:
        """Write one message (one ``sendall`` of header and body, so it leaves in as few pieces as possible)."""
        body = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
        self.sock.sendall(HEADER.pack(len(body)) + body)

    def _read_available(self) -> None:
        while not self._closed:
            try:
                chunk = self.sock.recv(READ_BYTES, socket.MSG_DONTWAIT)
            except (BlockingIOError, InterruptedError):
                return
            except ConnectionResetError:
                chunk = b""
            if not chunk:
                self._closed = True
                return
            self._buffer += chunk

    def _pop(self) -> tuple[bool, object]:
        if len(self._buffer) < HEADER.size:
            return False, None
        (length,) = HEADER.unpack_from(self._buffer)
        end = HEADER.size + length
        if len(self._buffer) < end:
            return False, None
        message = pickle.loads(memoryview(self._buffer)[HEADER.size:end])
        del self._buffer[:end]
        return True, message

    def take(self) -> list[object]:
        """Every complete message that has arrived, oldest first (never blocks)."""
        self._read_available()
        out = []
        while True:
            ok, message = self._pop()
            if not ok:
                return out
            out.append(message)

    def wait(self, timeout_s: float | None) -> object:
        """The next complete message; raises TimeoutError after ``timeout_s`` [s] (None: no limit) and
        :class:`WireClosed` when the other end closed before sending one."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            ok, message = self._pop()
            if ok:
                return message
            if self._closed:
                raise WireClosed("the other end of the render socket closed")
            left = None if deadline is None else deadline - time.monotonic()
            if left is not None and left <= 0:
                raise TimeoutError(f"no complete message within {timeout_s:g} s")
            select.select([self.sock], [], [], left)
            self._read_available()

    def close(self) -> None:
        """Close this end."""
        self.sock.close()

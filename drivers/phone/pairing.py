"""Which sender the phone driver listens to, and the sequence-number floor of the project's packets.

Rules (the driver applies them to every datagram, in this order):

1. The first sender of a valid packet is paired; datagrams from anyone else are dropped (``foreign_sender``)
   while the paired sender is heard from.
2. Once the paired sender has sent nothing valid for longer than the watchdog, the next sender of a valid
   packet takes over (``re_paired``, logged). An app restarted on the phone opens a new source port, so
   this is how it gets back in. With a pairing key every valid packet is signed, so only a signed sender
   can take over.
3. The operator may forget the paired sender (:meth:`Pairing.forget`); the next valid sender pairs.
4. Project packets must carry a sequence number above every one accepted before, across re-pairs and
   silences (so neither a replay nor a late burst of old packets moves the arm). Only an operator's
   ``forget`` without a pairing key clears the floor (an unsigned sender can forge any number anyway).
"""

from __future__ import annotations

import math


class Pairing:
    """Pairing state (see the module docstring).

    Args:
        watchdog_s: silence [s] after which another sender may take over.
        keyed: whether a pairing key is in use.
    """

    def __init__(self, watchdog_s: float, keyed: bool) -> None:
        self.watchdog_s, self.keyed = watchdog_s, keyed
        self.peer: tuple | None = None
        self.heard_s = -math.inf  # monotonic time [s] of the last valid packet from the peer
        self.last_seq: int | None = None

    def silent(self, t_s: float) -> bool:
        """Whether the paired sender has sent nothing valid for longer than the watchdog."""
        return t_s - self.heard_s > self.watchdog_s

    def admits(self, addr: tuple, t_s: float) -> bool:
        """Whether a datagram from ``addr`` is worth decoding (the peer, or anyone when there is none or it
        went silent)."""
        return self.peer is None or addr == self.peer or self.silent(t_s)

    def in_sequence(self, seq: int | None) -> bool:
        """Whether a packet's sequence number (None: an app packet, which has none) is new."""
        return seq is None or self.last_seq is None or seq > self.last_seq

    def accept(self, addr: tuple, seq: int | None, t_s: float) -> str | None:
        """Record a valid packet from ``addr``; returns a message when this (re)paired the driver."""
        if seq is not None:
            self.last_seq = seq
        previous, self.peer = self.peer, addr
        silence_s, self.heard_s = t_s - self.heard_s, t_s
        if previous is None:
            return f"phone: paired with {_name(addr)}"
        if previous != addr:
            return (f"phone: re-paired with {_name(addr)} after {silence_s:.2f} s of silence from {_name(previous)}"
                    + (" (signed)" if self.keyed else ""))
        return None

    def forget(self) -> str | None:
        """The operator's re-pair: forget the peer (and, without a key, the sequence floor)."""
        if self.peer is None:
            return None
        previous, self.peer, self.heard_s = self.peer, None, -math.inf
        if not self.keyed:
            self.last_seq = None
        return f"phone: operator re-pair: forgot {_name(previous)}; the next sender of a valid packet pairs"


def _name(addr: tuple) -> str:
    return f"{addr[0]}:{addr[1]}"

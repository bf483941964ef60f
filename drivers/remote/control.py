"""Who may move the arm: one controlling station at a time, the e-stop latch and the dead-man re-arm rule.

Pure state (no network), fed by the remote driver from what arrived:

- **Control.** A station claims control; the first claim wins while nobody holds it, later claims are refused
  (those stations are observers: they see everything and command nothing). A claim needs the station's
  liveliness token to be present, so a holder can always be lost. The holder releases control, or is lost
  when its token goes; then the next claim wins.
- **Re-arm.** After any change of holder, a loss, or an e-stop reset the arm is *disarmed*: commands pass with the
  dead-man forced released until the holder sends one with the dead-man released; then motion needs a fresh press.
- **E-stop.** Any station (holder or observer) latches it; only the holder resets it. While latched nothing moves.
- **Fault.** A lost holder leaves a fault ("station X lost") that clears once a holder re-arms.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class ControlState:
    """The arbiter's state; ``counts`` are merged into the driver's counters."""

    holder: str = ""
    present: set[str] = field(default_factory=set)
    armed: bool = False
    estop_by: str = ""
    fault: str = ""
    counts: dict[str, int] = field(default_factory=lambda: dict.fromkeys(
        ("claims_granted", "claims_refused", "releases", "stations_lost", "estops", "estop_resets",
         "resets_refused"), 0))

    @property
    def estopped(self) -> bool:
        return bool(self.estop_by)

    def appeared(self, station: str) -> None:
        """A station's liveliness token appeared."""
        self.present.add(station)

    def vanished(self, station: str) -> bool:
        """A station's token went; True when it held control (now released, with a fault)."""
        self.present.discard(station)
        if station != self.holder:
            return False
        self.holder, self.armed = "", False
        self.fault = f"station {station} lost: the dead-man counts as released; claim control and press it afresh"
        self.counts["stations_lost"] += 1
        return True

    def claim(self, station: str) -> str:
        """``granted`` (also when ``station`` already holds control) or ``refused``."""
        if station == self.holder:
            return "granted"
        if self.holder or station not in self.present:
            self.counts["claims_refused"] += 1
            return "refused"
        self.holder, self.armed = station, False
        self.counts["claims_granted"] += 1
        return "granted"

    def release(self, station: str) -> str:
        """``released`` when ``station`` held control, else ``not_holder``."""
        if station != self.holder:
            return "not_holder"
        self.holder, self.armed = "", False
        self.counts["releases"] += 1
        return "released"

    def estop(self, station: str) -> bool:
        """Latch the e-stop (any station); True when it was not latched before."""
        self.armed = False
        if self.estop_by:
            return False
        self.estop_by = station
        self.counts["estops"] += 1
        return True

    def reset(self, station: str) -> bool:
        """Reset the e-stop: only the holder may; True when it was latched and is now reset."""
        if not self.estop_by:
            return False
        if station != self.holder:
            self.counts["resets_refused"] += 1
            return False
        self.estop_by, self.armed = "", False
        self.counts["estop_resets"] += 1
        return True

    def gate(self, enable: bool) -> bool:
        """The dead-man the loop may act on, given the holder's ``enable``: the re-arm rule and the e-stop."""
        if self.estop_by or not self.holder:
            return False
        if not self.armed:
            if enable:
                return False
            self.armed, self.fault = True, ""
        return enable

"""One session's configuration: rates, names of the plugins, limits, outputs. Validated at construction."""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from pathlib import Path

from app.core.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_URDF = ROOT / "urdf" / "hmm_arm.urdf"


@dataclass(frozen=True)
class SessionConfig:
    """Everything the loop needs to run one session.

    Attributes:
        world, driver, resolver, actuators: registered plugin names.
        controller: joint controller name (hydraulic backend); control_hz its sampling rate [Hz].
        urdf, tool_link: the arm; home: home pose override [rad] (None: zero pose or mid-range).
        physics_hz: fixed physics rate [Hz]; loop_hz: command/resolver rate [Hz]; poll_hz: driver poll rate [Hz].
        max_linear_mps, max_angular_radps: speeds a full-scale normalised twist means [m/s], [rad/s].
        duration_s: session length [s] (None: until the driver or world ends it, or Ctrl-C).
        headless: DIRECT physics, no windows, run as fast as possible; else paced to the wall clock.
        gui: open PyBullet's GUI (interactive only).
        seed: RNG seed for the world and sensor noise.
        record_path: Rerun .rrd to write (None: no recording); metrics_path: metrics JSON (None: none).
        progress: show a progress bar on long headless runs.
        extra: the parsed CLI namespace, for plugin-specific flags.
    """

    world: str = "empty"
    driver: str = "scripted"
    resolver: str = "seed"
    actuators: str = "ideal"
    controller: str = "damped"
    control_hz: float = 200.0
    urdf: Path = DEFAULT_URDF
    tool_link: str = "tool"
    home: tuple[float, ...] | None = None
    physics_hz: float = 1000.0
    loop_hz: float = 100.0
    poll_hz: float = 100.0
    max_linear_mps: float = 0.25
    max_angular_radps: float = 0.5
    duration_s: float | None = 30.0
    headless: bool = True
    gui: bool = False
    seed: int = 0
    record_path: Path | None = None
    metrics_path: Path | None = None
    progress: bool = False
    extra: argparse.Namespace = field(default_factory=argparse.Namespace, compare=False)

    def __post_init__(self) -> None:
        for name in ("physics_hz", "loop_hz", "poll_hz", "control_hz", "max_linear_mps", "max_angular_radps"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"{name} must be > 0, got {getattr(self, name)!r}")
        ratio = self.physics_hz / self.loop_hz
        if abs(ratio - round(ratio)) > 1e-9 or ratio < 1:
            raise ConfigError(f"physics_hz ({self.physics_hz}) must be a whole multiple of loop_hz ({self.loop_hz})")
        if self.duration_s is not None and not self.duration_s > 0:
            raise ConfigError(f"duration_s must be > 0 seconds, got {self.duration_s!r}")
        if self.gui and self.headless:
            raise ConfigError("--gui needs interactive mode; drop --headless")

    @property
    def physics_dt_s(self) -> float:
        """Physics step [s]."""
        return 1.0 / self.physics_hz

    @property
    def loop_dt_s(self) -> float:
        """Control tick [s]."""
        return 1.0 / self.loop_hz

    @property
    def steps_per_tick(self) -> int:
        """Physics steps per control tick."""
        return round(self.physics_hz / self.loop_hz)

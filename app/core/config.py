"""One session's configuration: rates, plugin names and their settings, limits, outputs. Validated at construction.

Each field declares its command-line flag (:func:`~app.core.settings.setting`), so the defaults are written here
once and the CLI's flags are generated from them. The chosen plugins' own settings ride along typed
(``driver_config``, ``world_config``, ``actuator_config``; None: that plugin's defaults).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from app.core.aids_config import AidsConfig
from app.core.errors import ConfigError
from app.core.settings import Settings, label, setting

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_URDF = ROOT / "urdf" / "hmm_arm.urdf"
GRASP_MODES: dict[str, bool] = {"constraint": True, "friction": False}  # mode -> creates a fixed constraint


def parse_size(text: str) -> tuple[int, int]:
    """``WIDTHxHEIGHT`` in pixels -> (width, height)."""
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ConfigError(f"expected WIDTHxHEIGHT in pixels (e.g. 320x240), got {text!r}") from None
    return width, height


@dataclass(frozen=True)
class SafetyConfig(Settings):
    """Joint-limit margin and the singularity thresholds of the safety layer."""

    TITLE = "safety limits"
    limit_margin_rad: float = setting(0.01, "--limit-margin", "distance kept from every joint limit", unit="rad",
                                      ge=0, le=0.5)
    sigma_slow: float = setting(0.05, "--sigma-slow", "sigma_min of J below which motion toward a singularity "
                                "slows", gt=0, le=10)
    sigma_stop: float = setting(0.01, "--sigma-stop", "sigma_min of J at which motion toward a singularity stops",
                                ge=0, le=10)

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.sigma_stop < self.sigma_slow:
            raise ConfigError(f"--sigma-stop ({self.sigma_stop:g}) must be below --sigma-slow ({self.sigma_slow:g})")


@dataclass(frozen=True)
class GraspConfig(Settings):
    """Grasp settings: mode, consecutive two-finger contact ticks, constraint force limit [N], drop distance [m]."""

    TITLE = "grasping"
    mode: str = setting("constraint", "--grasp", "constraint: both fingers in contact for N ticks while closing "
                        "weld the object to the palm (the seed's Gazebo gripper); friction: contact friction alone "
                        "holds it", choices=tuple(GRASP_MODES))
    contact_ticks: int = setting(3, "--grasp-contact-ticks", "consecutive control ticks of two-finger contact for "
                                 "a grasp", ge=1, le=1000)
    max_force_n: float = setting(1.0e6, help="force limit of the grasp constraint", unit="N", gt=0, le=1e9)
    drop_distance_m: float = setting(0.05, help="a held object this far from its grasp pose is dropped", unit="m",
                                     gt=0, le=10)


@dataclass(frozen=True)
class RecordingConfig(Settings):
    """How a recording is written: telemetry rate, compaction, command log, live viewer."""

    TITLE = "recording"
    record_hz: float | None = setting(None, "--record-hz", "record the per-tick telemetry at HZ, a divisor of "
                                      "--loop-hz (default: every tick)", unit="Hz", gt=0, le=100_000)
    compact: bool = setting(True, "--no-compact", "keep the live recording as written (default: compact it when "
                            "the session ends; the live file then has no footer index, which compaction writes, "
                            "so a long session's memory stays flat)")
    commands_out: Path | None = setting(None, "--commands-out", "write the operator command stream here (default "
                                        "with --record: REC.commands.jsonl)")
    viewer: bool = setting(False, "--viewer", "also stream the session to a live Rerun viewer")
    in_loop: bool = setting(False, "--record-in-loop", "write the recording in the loop's own process (default: "
                            "a recorder process of its own, so the loop does not pay for it)")
    overwrite: bool = setting(False, "--overwrite", "replace an existing --record file and its command log "
                              "(default: refuse to)")


@dataclass(frozen=True)
class CameraConfig(Settings):
    """Operator cameras (``app.operator.cameras``); the names are checked when the cameras are set up."""

    TITLE = "cameras"
    cameras: str = setting("none", "--cameras", "cameras to render: a preset (head+tool, stereo, tracking, "
                           "stereo-tracking, none) or names joined by '+' from head, tool, left, right, track, "
                           "track_left, track_right", metavar="CONFIG")
    size_px: tuple[int, int] = setting((320, 240), "--camera-size", "image size [px] (default 320x240)",
                                       ge=16, le=4096, parse=parse_size, metavar="WxH")
    rate_hz: float = setting(10.0, "--camera-hz", "capture rate of simulated time", unit="Hz", gt=0, le=1000)
    video_delay_ms: float = setting(0.0, "--video-delay", "extra delay before a camera frame reaches the operator",
                                    unit="ms", ge=0, le=10_000)
    renderer: str = setting("auto", "--camera-renderer", "auto: PyBullet's EGL plugin where it loads, else "
                            "TinyRenderer", choices=("auto", "egl", "tiny"))
    codec: str = setting("av1", "--camera-codec", "how recorded frames are stored: av1 or h264 (a Rerun "
                         "VideoStream per camera, ~2 MB/min for two 320x240 cameras; the viewer decodes AV1 itself, "
                         "H.264 only with ffmpeg installed) or jpeg (an image per frame, ~11 MB/min)",
                         choices=("av1", "h264", "jpeg"))
    quality: int = setting(60, "--camera-quality", "JPEG quality of the operator's frames and of recorded frames "
                           "with --camera-codec jpeg (60: ~13 MB/min for two 320x240 cameras)", ge=1, le=100)
    render_in: str = setting("process", "--render-in", "render in a separate process or in the loop's process",
                             choices=("process", "loop"))

    def __post_init__(self) -> None:
        super().__post_init__()
        if len(self.size_px) != 2:
            raise ConfigError(f"--camera-size needs a width and a height, got {self.size_px!r}")


@dataclass(frozen=True)
class ConsoleConfig(Settings):
    """The operator console window of interactive sessions."""

    TITLE = "operator console"
    enabled: bool = setting(True, "--no-console", "interactive mode without the operator console window")
    rate_hz: float = setting(15.0, "--console-hz", "console redraw rate", unit="Hz", gt=0, le=240)


@dataclass(frozen=True)
class InjectionConfig(Settings):
    """Latency, jitter and loss injected on the command path (``app.session.injection``)."""

    TITLE = "latency injection (command path)"
    delay_ms: float = setting(0.0, "--inject-delay", "command delay", unit="ms", ge=0, le=10_000)
    jitter_ms: float = setting(0.0, "--inject-jitter", "uniform jitter around the delay, +-MS", unit="ms", ge=0,
                               le=10_000)
    loss: float = setting(0.0, "--inject-loss", "probability a command is lost", ge=0, lt=1)

    @property
    def active(self) -> bool:
        """True when anything is injected."""
        return bool(self.delay_ms or self.jitter_ms or self.loss)


@dataclass(frozen=True)
class SessionConfig(Settings):
    """Everything the loop needs to run one session.

    Attributes:
        world, driver, resolver, actuators: registered plugin names.
        controller: joint controller name (hydraulic backend); control_hz its sampling rate [Hz].
        urdf, tool_link: the arm; home: home pose override [rad] (None: zero pose or mid-range).
        physics_hz: fixed physics rate [Hz]; loop_hz: command/resolver rate [Hz]; poll_hz: driver poll rate [Hz].
        max_linear_mps, max_angular_radps: speeds a full-scale normalised twist means [m/s], [rad/s].
        duration_s: session length [s] (None: until the driver or world ends it, or Ctrl-C). The CLI leaves
            it None for interactive runs without ``--duration``.
        headless: DIRECT physics, no windows, run as fast as possible; else paced to the wall clock (the CLI
            runs interactive unless ``--headless``).
        gui: open PyBullet's GUI (interactive only).
        seed: RNG seed for the world and sensor noise.
        record_path: Rerun .rrd to write (None: no recording); metrics_path: metrics JSON (None: none).
        progress: show a progress bar on long headless runs (the CLI shows it unless ``--no-progress``).
        safety, grasp, recording, cameras, console, injection, aids: the session's sub-settings.
        driver_config, world_config, actuator_config: the chosen plugins' settings (their ``config_class``;
            None: the plugin's defaults).
    """

    world: str = setting("empty", "--world", "task world")
    driver: str = setting("scripted", "--driver", "operator interface")
    resolver: str = setting("seed", "--resolver", "redundancy resolver")
    actuators: str = setting("hydraulic", "--actuators", "actuator backend")
    controller: str = setting("damped", "--controller", "joint controller of the hydraulic backend (damped: velocity "
                                "feedforward, observer feedback, active pressure damping)")
    control_hz: float = setting(200.0, "--control-hz", "joint controller sampling rate, independent of the physics "
                                "rate", unit="Hz", gt=0, le=100_000)
    urdf: Path = setting(DEFAULT_URDF, "--urdf", "arm URDF (default urdf/hmm_arm.urdf)")
    tool_link: str = setting("tool", "--tool-link", "the URDF link the resolver controls")
    home: tuple[float, ...] | None = setting(None, "--home", "home pose", unit="rad", metavar="Q1,Q2,...",
                                             ge=-1e3, le=1e3)
    physics_hz: float = setting(1000.0, "--physics-hz", "physics rate", unit="Hz", gt=0, le=100_000)
    loop_hz: float = setting(100.0, "--loop-hz", "command/resolver rate", unit="Hz", gt=0, le=100_000)
    poll_hz: float = setting(100.0, "--poll-hz", "driver poll rate", unit="Hz", gt=0, le=100_000)
    max_linear_mps: float = setting(0.25, "--max-linear", "tool speed of a full-scale command", unit="m/s", gt=0,
                                    le=10)
    max_angular_radps: float = setting(0.5, "--max-angular", "tool rotation speed of a full-scale command",
                                       unit="rad/s", gt=0, le=10)
    duration_s: float | None = setting(60.0, "--duration", "session length (default: until the driver finishes; "
                                       "60 s cap headless)", unit="s", gt=0, le=1e7, cli_default=None)
    headless: bool = setting(True, "--headless", "no windows; run as fast as possible (at the wall clock with a live "
                              "device)", cli_default=False)
    gui: bool = setting(False, "--gui", "open PyBullet's GUI (interactive mode)")
    seed: int = setting(0, "--seed", "RNG seed for the world and sensor noise", ge=0, le=2**32 - 1)
    record_path: Path | None = setting(None, "--record", "write a Rerun .rrd recording", metavar="PATH")
    metrics_path: Path | None = setting(None, "--metrics-out", "write the metrics JSON", metavar="FILE")
    progress: bool = setting(False, "--no-progress", "hide the progress bar of headless runs", cli_default=True)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    grasp: GraspConfig = field(default_factory=GraspConfig)
    recording: RecordingConfig = field(default_factory=RecordingConfig)
    cameras: CameraConfig = field(default_factory=CameraConfig)
    console: ConsoleConfig = field(default_factory=ConsoleConfig)
    injection: InjectionConfig = field(default_factory=InjectionConfig)
    aids: AidsConfig = field(default_factory=AidsConfig)
    driver_config: object | None = None
    world_config: object | None = None
    actuator_config: object | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        ratio = self.physics_hz / self.loop_hz
        if abs(ratio - round(ratio)) > 1e-9 or ratio < 1:
            raise ConfigError(f"--physics-hz ({self.physics_hz:g}) must be a whole multiple of --loop-hz "
                              f"({self.loop_hz:g})")
        if self.duration_s is not None and self.duration_s < self.loop_dt_s - 1e-12:
            raise ConfigError(f"--duration {self.duration_s:g} s is shorter than one control tick "
                              f"({self.loop_dt_s:g} s at --loop-hz {self.loop_hz:g})")
        if self.gui and self.headless:
            raise ConfigError("--gui needs interactive mode; drop --headless")
        rate = self.recording.record_hz
        if rate is not None and (self.loop_hz / rate < 1 or abs(self.loop_hz / rate - round(self.loop_hz / rate))
                                 > 1e-9):
            raise ConfigError(f"{label(self.recording, 'record_hz')} {rate:g} must divide --loop-hz "
                              f"{self.loop_hz:g} (e.g. 100, 50, 25, 20 or 10 at 100 Hz)")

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

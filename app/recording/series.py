"""What each recorded time series means: its name, unit and the names of its components.

The review layout (:mod:`app.recording.blueprint`) gives every plotted entity these names and distinct colours,
so every legend reads ``shoulder_yaw``, ``vx`` or ``gripper`` instead of ``q[0]``, and puts the units in the
panel titles. Per-tick vectors keep their documented order (docs/recording.md): chain joints in URDF order,
actuator channels (valves, pressures, flows) are the chain joints then the gripper, twists are
``vx vy vz wx wy wz`` (m/s, rad/s), the tool pose is ``x y z qx qy qz qw`` (m, unit quaternion).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from app.core.errors import ConfigError

TWIST = ("vx", "vy", "vz", "wx", "wy", "wz")
POSE = ("x", "y", "z", "qx", "qy", "qz", "qw")
# distinct on a dark background, in order: the first k are one plot's k series (k <= 10)
PALETTE = ((31, 119, 255), (255, 127, 14), (44, 200, 44), (230, 40, 40), (170, 110, 230), (160, 100, 75),
           (240, 110, 200), (200, 200, 200), (210, 210, 30), (23, 210, 230))
AXES = ((240, 70, 70), (70, 210, 70), (80, 140, 255))  # x, y, z (the 3D view's axis colours)


@dataclass(frozen=True)
class Series:
    """A scalar entity's meaning.

    Attributes:
        title: the quantity, for a panel title.
        unit: its SI unit (or "-", "0/1", "ticks", "count"), shown in brackets.
        names: component names (a 1-D row of that many scalars).
        colours: one RGB per component.
    """

    title: str
    unit: str
    names: tuple[str, ...]
    colours: tuple[tuple[int, int, int], ...]

    def __post_init__(self) -> None:
        if len(self.names) != len(self.colours):
            raise ConfigError(f"series {self.title!r}: {len(self.names)} names but {len(self.colours)} colours; "
                              "give one colour per name")

    @property
    def label(self) -> str:
        """Panel title: quantity and unit, e.g. ``joint angle q [rad]``."""
        return f"{self.title} [{self.unit}]"


def legible(rgb: Sequence[int], floor: int = 110) -> tuple[int, int, int]:
    """``rgb`` lightened until its brightest channel reaches ``floor``, so it shows on the viewer's dark plots."""
    top = max(max(rgb), 1)
    scale = max(1.0, floor / top)
    return tuple(min(255, round(c * scale) + (floor - top if top < 8 else 0)) for c in rgb)


def _palette(names: Sequence[str]) -> tuple[tuple[int, int, int], ...]:
    return tuple(PALETTE[i % len(PALETTE)] for i in range(len(names)))


def _twist_colours(light: bool) -> tuple[tuple[int, int, int], ...]:
    """x y z colours for linear then angular components; the commanded twist in lighter tints."""
    axes = tuple(tuple(int(c + (255 - c) * 0.55) for c in rgb) if light else rgb for rgb in AXES)
    return axes + axes


# path -> (title, unit, component naming): "joints" chain joint names, "actuators" joints then gripper,
# a tuple: fixed names
FIXED: dict[str, tuple[str, str, str | tuple[str, ...]]] = {
    "/telemetry/joints/q": ("joint angle q", "rad", "joints"),
    "/telemetry/joints/qd": ("joint speed qd", "rad/s", "joints"),
    "/telemetry/joints/qd_command": ("commanded joint speed", "rad/s", "joints"),
    "/telemetry/joints/torque": ("joint torque", "N m", "joints"),
    "/telemetry/joints/load_rnea": ("gravity+inertia load (RNEA)", "N m", "joints"),
    "/telemetry/encoders": ("encoder reading", "ticks", "joints"),
    "/telemetry/valves": ("valve signal, 0.5 closed", "-", "actuators"),
    "/telemetry/hydraulics/pressure": ("load pressure P_L", "Pa", "actuators"),
    "/telemetry/hydraulics/flow": ("load flow Q_L", "m^3/s", "actuators"),
    "/telemetry/hydraulics/gripper_force": ("gripper force", "N", ("gripper",)),
    "/telemetry/hydraulics/pressure_measured": ("measured load pressure (transducers)", "Pa", "actuators"),
    "/telemetry/hydraulics/supply": ("pump: supply pressure [Pa], flows [m^3/s], flow share", "mixed",
                                     ("supply pressure", "pump flow", "valve demand", "flow share")),
    "/telemetry/joints/qd_estimate": ("observer joint speed estimate", "rad/s", "joints"),
    "/telemetry/tool/pose": ("tool pose", "m, -", POSE),
    "/telemetry/tool/twist": ("achieved tool twist", "m/s, rad/s", TWIST),
    "/telemetry/command/twist": ("commanded tool twist", "m/s, rad/s", tuple(f"{n} cmd" for n in TWIST)),
    "/telemetry/command/enable": ("dead-man held", "0/1", ("dead-man",)),
    "/telemetry/resolver/locked_joint": ("locked-joint candidate", "index", ("candidate",)),
    "/telemetry/resolver/sigma_min": ("smallest singular value of J", "-", ("sigma_min",)),
    "/telemetry/resolver/manipulability": ("manipulability sqrt(det J J^T)", "-", ("manipulability",)),
    "/telemetry/resolver/limiter": ("safety limiter (index)", "index", ("limiter",)),
    "/telemetry/latency/input_to_command_s": ("input to command", "s", ("input to command",)),
    "/telemetry/latency/input_to_valve_s": ("input to valve", "s", ("input to valve",)),
    "/telemetry/latency/video_s": ("video age", "s", ("video age",)),
    "/telemetry/task/progress": ("task progress", "0..1", ("progress",)),
    "/telemetry/task/success": ("task success", "0/1", ("success",)),
    "/telemetry/task/held": ("object held", "0/1", ("held",)),
}
SUFFIX_UNITS = (("_m", "m"), ("_deg", "deg"), ("_rad", "rad"), ("_s", "s"), ("_n", "N"), ("_j", "J"),
                ("_kg", "kg"), ("_mps", "m/s"))
LATENCY = ("/telemetry/latency/input_to_command_s", "/telemetry/latency/input_to_valve_s", "/telemetry/latency/video_s")
SINGLE_COLOURS = {  # single series that share a plot (or stand for one kind of value) get distinct colours
    "/telemetry/latency/input_to_command_s": (80, 170, 255), "/telemetry/latency/input_to_valve_s": (255, 150, 40),
    "/telemetry/latency/video_s": (90, 220, 120), "/telemetry/task/progress": (80, 170, 255),
    "/telemetry/task/held": (255, 150, 40), "/telemetry/task/success": (90, 220, 120)}


def unit_of(key: str) -> tuple[str, str]:
    """(quantity, unit) from a name with an SI suffix, e.g. ``insertion_depth_m`` -> (insertion depth, m)."""
    for suffix, unit in SUFFIX_UNITS:
        if key.lower().endswith(suffix):
            return key[: -len(suffix)].replace("_", " "), unit
    return key.replace("_", " "), "count" if key.endswith(("through", "count")) else "-"


def describe(path: str, width: int, joint_names: Sequence[str]) -> Series:
    """The meaning of the scalar entity ``path`` whose rows hold ``width`` values."""
    leaf = path.rsplit("/", 1)[-1]
    if path in FIXED:
        title, unit, naming = FIXED[path]
        if naming == "joints":
            names = tuple(joint_names)
        elif naming == "actuators":
            names = (*joint_names, "gripper")
        else:
            names = naming
    elif path.startswith("/telemetry/task/"):
        title, unit = unit_of(leaf)
        names = (title,)
    elif path == "/telemetry/resolver/locked_joints":
        title, unit, names = "locked joints", "index", tuple(f"locked {k + 1}" for k in range(width))
    elif path.startswith("/telemetry/cameras/") and path.endswith("/mount"):
        title, unit = f"{path.split('/')[3]} camera mount", "rad, rad/s"
        names = ("azimuth", "altitude", "azimuth rate", "altitude rate")
    elif path.startswith("/telemetry/driver/"):
        title, unit, names = leaf.replace("_", " "), "count", (leaf.replace("_", " "),)
    else:
        title, unit, names = leaf.replace("_", " "), "-", (leaf,)
    if len(names) != width:  # another arm or a backend with other channels: fall back to indices
        names = names[:width] + tuple(f"{leaf}[{i}]" for i in range(len(names), width))
    if path in ("/telemetry/tool/twist", "/telemetry/command/twist") and width == 6:
        colours = _twist_colours(light=path == "/telemetry/command/twist")
    elif path in SINGLE_COLOURS:
        colours = (SINGLE_COLOURS[path],) * width
    else:
        colours = _palette(names)
    return Series(title, unit, names, colours)


def state_entity(path: str) -> str:
    """Where the state bands of the state index at ``path`` are recorded: ``/telemetry/lights/interface`` ->
    ``/telemetry/states/lights/interface``."""
    return "/telemetry/states" + path.removeprefix("/telemetry")


@dataclass(frozen=True)
class StateSeries:
    """A scalar entity holding a state index (e.g. a light's state): the states' names and colours.

    The recorder also records :func:`state_entity` of it: one series per state, at the state's index while
    the entity is in that state and absent (NaN) otherwise, so the plot shows named, coloured bands.
    """

    names: tuple[str, ...]
    colours: tuple[tuple[int, int, int], ...]

    def __post_init__(self) -> None:
        if not self.names or len(self.names) != len(self.colours):
            raise ConfigError(f"state series need one colour per state name; got {len(self.names)} names and "
                             f"{len(self.colours)} colours")

"""The session command line: two-phase parsing, help that imports only what it describes, plugin flags, old
spellings as deprecated aliases, and one-line errors naming the flag for every out-of-range number."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
import typing
from collections.abc import Iterator
from pathlib import Path

import pytest

from app.actuation.actuators.config import HydraulicConfig
from app.cli.main import main
from app.cli.parser import PLUGIN_FIELDS, parse_config
from app.core.config import CameraConfig, InjectionConfig, SafetyConfig, SessionConfig
from app.core.errors import ConfigError
from app.core.settings import Flag, Settings, flag_of, walk
from drivers.phone import PhoneConfig
from drivers.scripted import ScriptedConfig
from worlds.hoist_chain import ChainConfig

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ("pybullet", "pinocchio", "rerun", "cv2", "eigenpy")

# every renamed flag: (selector flags, old spelling, value or None for a switch, new spelling)
RENAMED = [
    (["--driver", "gamepad"], "--mapping", "mk1", "--gamepad-mapping"),
    (["--driver", "master_arm"], "--serial-port", "/dev/ttyACM0", "--master-port"),
    (["--driver", "master_arm"], "--baud", "9600", "--master-baud"),
    (["--driver", "master_arm"], "--calibration", "master.json", "--master-calibration"),
    (["--driver", "master_arm"], "--recalibrate", None, "--master-recalibrate"),
    (["--driver", "phone"], "--udp-bind", "127.0.0.1", "--phone-bind"),
    (["--driver", "phone"], "--udp-port", "6000", "--phone-port"),
    (["--driver", "phone"], "--pair-key", "a long secret", "--phone-pair-key"),
    (["--world", "pin_place"], "--hole-clearance", "0.01", "--pin-hole-clearance"),
    (["--world", "pin_place"], "--plate-thickness", "0.04", "--pin-plate-thickness"),
    (["--world", "pin_place"], "--plate-gap", "0.12", "--pin-plate-gap"),
    (["--world", "hoist_chain"], "--chain", "simple", "--hoist-chain"),
    (["--world", "hoist_chain"], "--chain-mass", "500", "--hoist-chain-mass"),
    (["--world", "hoist_chain"], "--chain-links", "5", "--hoist-chain-links"),
    (["--world", "hoist_chain"], "--link-length", "0.6", "--hoist-chain-link-length"),
    (["--world", "hoist_chain"], "--link-width", "0.3", "--hoist-chain-link-width"),
    (["--world", "hoist_chain"], "--link-bar", "0.05", "--hoist-chain-link-bar"),
    (["--world", "hoist_chain"], "--chain-substeps", "2", "--hoist-chain-substeps"),
]


def _help_modules(argv: list[str]) -> tuple[str, list[str]]:
    """Run ``python main.py ARGV --help`` in a fresh interpreter: (help text, the project and heavy modules it
    imported)."""
    code = ("import json, sys, contextlib, io\nfrom app.cli.main import main\nout = io.StringIO()\n"
            "with contextlib.redirect_stdout(out), contextlib.suppress(SystemExit):\n"
            f"    main({[*argv, '--help']!r})\n"
            "print(json.dumps([out.getvalue(), sorted(m for m in sys.modules if m.split('.')[0] in "
            f"('drivers', 'worlds', 'app') or m in {HEAVY!r})]))")
    run = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    text, modules = json.loads(run.stdout)
    return text, modules


def test_top_level_help_imports_no_physics_kinematics_recording_or_rendering() -> None:
    text, modules = _help_modules([])
    assert "--world" in text and "--scripted-full-stick-m" in text and "--hydraulics-config" in text
    assert "--phone-port" not in text  # only the chosen (default) plugins' flags
    assert not [m for m in modules if m in HEAVY], modules
    assert not [m for m in modules if m.startswith(("app.session", "app.recording", "app.operator", "app.robot"))]


def test_driver_help_imports_only_that_drivers_package() -> None:
    text, modules = _help_modules(["--driver", "gamepad"])
    assert "--gamepad-mapping" in text and "--scripted-full-stick-m" not in text
    drivers = {m for m in modules if m.startswith("drivers.") and m != "drivers.base"}
    assert drivers and all(m.startswith("drivers.gamepad") for m in drivers), drivers
    assert not [m for m in modules if m in HEAVY], modules


def test_a_plugins_flags_reach_its_typed_settings() -> None:
    cfg = parse_config(["--headless", "--world", "hoist_chain", "--hoist-chain", "simple", "--driver", "phone",
                        "--phone-port", "0", "--limit-margin", "0.02", "--cameras", "head+tool",
                        "--inject-delay", "5", "--hydraulic-model", "simple", "--controller", "pid"])
    assert cfg == SessionConfig(world="hoist_chain", driver="phone", controller="pid", progress=True,
                                world_config=ChainConfig(model="simple"), driver_config=PhoneConfig(port=0),
                                actuator_config=HydraulicConfig(model="simple"),
                                safety=SafetyConfig(limit_margin_rad=0.02), cameras=CameraConfig(cameras="head+tool"),
                                injection=InjectionConfig(delay_ms=5.0))


def test_defaults_of_the_command_line_and_of_session_config_agree() -> None:
    assert parse_config(["--headless"]) == SessionConfig(progress=True, driver_config=ScriptedConfig(),
                                                         actuator_config=HydraulicConfig())
    interactive = parse_config([])
    assert not interactive.headless and interactive.duration_s is None  # until the driver finishes
    assert parse_config(["--duration", "5"]).duration_s == 5.0


def test_a_flag_of_a_plugin_not_chosen_names_its_plugin() -> None:
    with pytest.raises(ConfigError, match=r"--phone-watchdog is a flag of --driver phone.*runs --driver scripted"):
        parse_config(["--headless", "--phone-watchdog", "0.5"])
    with pytest.raises(ConfigError, match=r"--hydraulics-config is a flag of --actuators hydraulic"):
        parse_config(["--headless", "--actuators", "ideal", "--hydraulics-config", "x.toml"])
    with pytest.raises(SystemExit):
        parse_config(["--headless", "--no-such-flag"])


def test_unknown_plugin_names_list_the_choices() -> None:
    for argv, kind in ((["--driver", "joystick"], "driver"), (["--world", "moon"], "world"),
                       (["--resolver", "magic"], "resolver"), (["--controller", "fuzzy"], "controller"),
                       (["--actuators", "electric"], "actuator backend")):
        with pytest.raises(ConfigError, match=f"unknown {kind} .*choose one of"):
            parse_config(["--headless", *argv])


def test_the_renamed_table_covers_every_old_spelling() -> None:
    declared = set()
    for _, (registry, _) in PLUGIN_FIELDS.items():
        for name in registry.names():
            cls = registry.config_class(name)
            declared |= {alias for flag in _flags(cls) for alias in flag.aliases} if cls else set()
    declared |= {alias for flag in _flags(SessionConfig) for alias in flag.aliases}
    assert declared == {old for _, old, _, _ in RENAMED}


@pytest.mark.parametrize(("selector", "old", "value", "new"), RENAMED, ids=[r[1] for r in RENAMED])
def test_old_spellings_still_work_with_one_deprecation_line(capsys, selector, old, value, new) -> None:
    given = [] if value is None else [value]
    assert parse_config(["--headless", *selector, old, *given]) == parse_config(["--headless", *selector, new,
                                                                                 *given])
    lines = capsys.readouterr().err.splitlines()
    assert lines == [f"warning: {old} is deprecated; use {new}"]


def _walk(cls: type[Settings]) -> Iterator[tuple[type[Settings], str, Flag, bool]]:
    """(settings class, field, flag, integer-valued) of every flag of ``cls``, nested classes included."""
    for owner, name, flag, tp in walk(cls):
        yield owner, name, flag, tp is int or (typing.get_origin(tp) is tuple and typing.get_args(tp)[0] is int)


def _flags(cls: type[Settings]) -> list[Flag]:
    return [flag for _, _, flag, _ in _walk(cls)]


def _numeric_flags() -> list[tuple[list[str], type[Settings], str, Flag, bool]]:
    """(selector flags, class, field, flag, integer) of every bounded flag of the session and of every plugin."""
    out = []
    for selector, cls in [([], SessionConfig)] + [
            ([flag_of(SessionConfig, name).name, plugin], registry.config_class(plugin))
            for name, (registry, _) in PLUGIN_FIELDS.items() for plugin in registry.names()]:
        for owner, name, flag, integer in _walk(cls) if cls is not None else ():
            if any(v is not None for v in (flag.gt, flag.ge, flag.lt, flag.le)):
                out.append((selector, owner, name, flag, integer))
    return out


NUMERIC = _numeric_flags()


@pytest.mark.parametrize(("selector", "owner", "name", "flag", "integer"), NUMERIC, ids=[n[3].name for n in NUMERIC])
def test_every_numeric_flag_refuses_nonfinite_and_out_of_range_values(capsys, selector, owner, name, flag,
                                                                       integer) -> None:
    text = "{0}x{0}" if flag.name == "--camera-size" else "{0},{0},{0},{0},{0},{0}" if "," in (
        flag.metavar or "") else "{0}"
    bad = ["-1000000000000"] if flag.ge is not None or flag.gt is not None else []
    bad += ["1000000000000"] if flag.le is not None or flag.lt is not None else []
    if not integer:
        bad += ["inf", "-inf", "nan"]
    assert bad, f"{flag.name} has no bound to test"
    for value in bad:
        argv = ["--headless", *selector, f"{flag.name}={text.format(value)}"]
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and err.startswith(f"error: {flag.name} must be "), (argv, err)


@pytest.mark.parametrize(("argv", "message"), [
    (["--max-linear", "inf"], "--max-linear must be a finite number [m/s] in (0, 10], got inf"),
    (["--max-linear", "1e308"], "--max-linear must be a finite number [m/s] in (0, 10], got 1e+308"),
    (["--duration", "inf"], "--duration must be a finite number of seconds in (0, 10000000], got inf"),
    (["--seed", "-1"], "--seed must be an integer in 0..4294967295, got -1"),
    (["--inject-delay", "inf"], "--inject-delay must be a finite number of milliseconds in [0, 10000], got inf"),
    (["--video-delay", "-1"], "--video-delay must be a finite number of milliseconds in [0, 10000], got -1.0"),
    (["--driver", "phone", "--phone-orientation-gain", "nan"],
     "--phone-orientation-gain must be a finite number [1/rad] in (0, 100], got nan"),
    (["--world", "pin_place", "--pin-length", "100"], "--pin-length must be a finite number of metres in (0, 1.2], "
     "got 100.0"),
    (["--driver", "phone", "--phone-watchdog", "inf"],
     "--phone-watchdog must be a finite number of seconds in (0, 2], got inf"),
    (["--driver", "master_arm", "--master-watchdog", "inf"],
     "--master-watchdog must be a finite number of seconds in (0, 2], got inf"),
    (["--physics-hz", "1000", "--loop-hz", "300"], "--physics-hz (1000) must be a whole multiple of --loop-hz (300)"),
    (["--record-hz", "30"], "--record-hz 30 must divide --loop-hz 100 (e.g. 100, 50, 25, 20 or 10 at 100 Hz)"),
])
def test_bad_values_are_one_line_errors_naming_the_flag(capsys, argv, message) -> None:
    assert main(["--headless", *argv]) == 2
    assert capsys.readouterr().err == f"error: {message}\n"


def test_every_numeric_flag_is_checked_and_admits_its_default() -> None:
    numeric = {n[3].name for n in NUMERIC}
    assert {"--physics-hz", "--duration", "--seed", "--phone-watchdog", "--master-watchdog", "--pin-length",
            "--inject-delay", "--video-delay", "--phone-orientation-gain", "--max-linear"} <= numeric
    for _, owner, name, flag, _ in NUMERIC:
        value = getattr(owner(), name)
        for v in value if isinstance(value, tuple) else () if value is None else (value,):
            assert flag.accepts(float(v)), f"{flag.name}: its default {value!r} is out of its own range"


def test_subcommands_and_emulators_are_listed(capsys) -> None:
    assert main(["emulate", "--help"]) == 0
    assert "master-arm, phone" in capsys.readouterr().out
    assert main(["bench", "--help"]) == 0
    assert "core, resolvers, hydraulics, worlds, feedback" in capsys.readouterr().out
    assert main(["emulate", "keyboard"]) == 2


def test_a_one_tick_session_prints_its_summary(capsys) -> None:
    assert main(["--headless", "--duration", "0.01", "--no-progress"]) == 0  # issue 15: it crashed here
    out = capsys.readouterr().out
    assert "1 ticks, end: duration" in out and "off-axis ratio n/a" in out  # the arm has not moved yet


def test_an_interrupted_session_exits_130_after_its_summary(tmp_path) -> None:
    rrd = tmp_path / "a b.rrd"
    proc = subprocess.Popen([sys.executable, "main.py", "--headless", "--actuators", "ideal", "--duration", "300",
                             "--no-progress", "--no-compact", "--record", str(rrd)], cwd=ROOT, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 60
    while not rrd.exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    time.sleep(0.3)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "end: interrupted" in out and f"rerun '{rrd}'" in out

"""Typed settings and lazy registries: validation in one place with flag-named errors, plugin settings resolved
by their plugin, name lists that agree with the registries they mirror, and flags that carry their plugin's
prefix and never collide."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import fields, replace
from pathlib import Path

import numpy as np
import pytest

from app.actuation.actuators import ACTUATORS
from app.actuation.actuators.config import HYDRAULIC_MODELS, HydraulicConfig
from app.actuation.controllers import CONTROLLERS
from app.cli.parser import PLUGIN_FIELDS
from app.control.resolvers import RESOLVERS
from app.core.config import GRASP_MODES, CameraConfig, GraspConfig, SafetyConfig, SessionConfig
from app.core.errors import ConfigError, UnknownNameError
from app.core.registry import Registry
from app.core.settings import Flag, flag_names, walk
from drivers import get_driver_plugin
from drivers.base import DriverContext
from drivers.phone import PhoneConfig
from drivers.phone.mapping import DIRECTIONS
from worlds import get_world_plugin
from worlds.hoist_chain import ChainConfig
from worlds.hoist_chain.config import CHAIN_MODEL_NAMES

ROOT = Path(__file__).resolve().parent.parent
# every plugin's flags start with its prefix
PREFIXES = {("driver", "scripted"): "--scripted-", ("driver", "gamepad"): "--gamepad-",
            ("driver", "spacemouse"): "--spacemouse-", ("driver", "master_arm"): "--master-",
            ("driver", "phone"): "--phone-", ("driver", "replay"): "--replay-", ("world", "pin_place"): "--pin-",
            ("world", "hoist_chain"): "--hoist-chain", ("actuators", "hydraulic"): "--hydraulic"}


def test_range_errors_name_the_flag_unit_and_range() -> None:
    with pytest.raises(ConfigError, match=r"^--phone-watchdog must be a finite number of seconds in \(0, 2\], "
                                          r"got inf$"):
        PhoneConfig(watchdog_s=float("inf"))
    with pytest.raises(ConfigError, match=r"^--phone-port must be an integer in 0\.\.65535, got -1$"):
        PhoneConfig(port=-1)
    with pytest.raises(ConfigError, match=r"^--phone-mapping must be one of: seed, unit, got 'sideways'$"):
        PhoneConfig(mapping="sideways")
    with pytest.raises(ConfigError, match=r"^--loop-hz must be a finite number \[Hz\] in \(0, 100000\], got nan$"):
        SessionConfig(loop_hz=float("nan"))
    with pytest.raises(ConfigError, match=r"^--home must be a finite number of radians in \[-1000, 1000\]"):
        SessionConfig(home=(0.0, float("nan")))
    with pytest.raises(ConfigError, match=r"^max_force_n must be a finite number of newtons in \(0, 1000000000\]"):
        GraspConfig(max_force_n=-1.0)  # a field without a flag is named by its field


def test_cross_field_checks_name_both_flags() -> None:
    with pytest.raises(ConfigError, match=r"--sigma-stop .* must be below --sigma-slow"):
        SafetyConfig(sigma_slow=0.01, sigma_stop=0.02)
    with pytest.raises(ConfigError, match="--gui needs interactive mode"):
        SessionConfig(gui=True, headless=True)
    with pytest.raises(ConfigError, match="--phone-pair-key must be at least 8 bytes"):
        PhoneConfig(pair_key="short")
    with pytest.raises(ConfigError, match=r"--hydraulics-config .* does not exist"):
        HydraulicConfig(config_path=ROOT / "no-such.toml")
    with pytest.raises(ConfigError, match="--gamepad-mapping 'mk9' is neither a shipped mapping"):
        get_driver_plugin("gamepad").config_class(mapping="mk9")


def test_flag_describe_reads_like_the_range() -> None:
    assert Flag(unit="s", gt=0, le=2).describe() == "a finite number of seconds in (0, 2]"
    assert Flag(ge=0, lt=1).describe() == "a finite number in [0, 1)"
    assert Flag(ge=1, le=100).describe(integer=True) == "an integer in 1..100"
    assert Flag(unit="Hz", gt=0).describe() == "a finite number [Hz] > 0"
    assert not Flag(gt=0).accepts(0.0) and Flag(gt=0).accepts(1e-9) and not Flag().accepts(float("inf"))


def test_a_plugin_gets_its_defaults_or_its_own_settings_only() -> None:
    ctx = DriverContext(("a",), -np.ones(1), np.ones(1), np.zeros(1), config=PhoneConfig())
    with pytest.raises(ConfigError, match="driver 'scripted' takes a ScriptedConfig, got a PhoneConfig"):
        get_driver_plugin("scripted").make(replace(ctx, waypoints=()))
    with pytest.raises(ConfigError, match="driver 'keyboard' takes no settings"):
        get_driver_plugin("keyboard").make(ctx)
    with pytest.raises(ConfigError, match="world 'pin_place' takes a PinConfig, got a ChainConfig"):
        get_world_plugin("pin_place").make(ChainConfig())
    assert get_world_plugin("hoist_chain").make(None).config == ChainConfig()
    with pytest.raises(ConfigError, match="actuator backend 'ideal' takes no settings"):
        ACTUATORS.get("ideal")(SessionConfig(actuator_config=HydraulicConfig()))


def test_registry_entries_are_imported_on_first_use_only() -> None:
    code = ("import sys\nfrom app.core.registry import Registry\n"
            "r = Registry('thing', {'hsv': 'colorsys:rgb_to_hsv'})\n"
            "r.register('half', 'fractions:Fraction', 1, config='decimal:Decimal')\n"
            "assert r.names() == ['hsv', 'half'] and 'hsv' in r and 'colorsys' not in sys.modules\n"
            "r.require('hsv')\nassert 'colorsys' not in sys.modules\n"
            "assert r.get('hsv')(1, 0, 0) == (0.0, 1.0, 1) and 'colorsys' in sys.modules\n"
            "assert r.config_class('half').__name__ == 'Decimal' and 'fractions' not in sys.modules\n"
            "assert r.get('half')(2) == 0.5\nprint('ok')")
    run = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert run.stdout.strip() == "ok", run.stderr


def test_registry_refuses_duplicates_and_lists_valid_names() -> None:
    r: Registry[int] = Registry("gizmo", {"a": "math:pi"})
    with pytest.raises(ConfigError, match="gizmo 'a' is registered twice"):
        r.register("a", 1)
    with pytest.raises(UnknownNameError, match="unknown gizmo 'b'; choose one of: a"):
        r.get("b")
    with pytest.raises(ConfigError, match=r"must look like 'package\.module:attribute'"):
        Registry("gizmo", {"c": "math.pi"}).get("c")


def test_every_registered_plugin_loads() -> None:
    for name in RESOLVERS:
        assert callable(RESOLVERS.get(name))
    for name in CONTROLLERS:
        assert CONTROLLERS.get(name).name == name
    for name in ACTUATORS:
        assert callable(ACTUATORS.get(name))


def test_name_lists_agree_with_the_registries_they_mirror() -> None:
    from app.actuation.hydraulics import MODELS
    from app.operator.cameras.mirror import RENDERERS
    from app.operator.cameras.render import RENDER_IN
    from worlds.hoist_chain.models import CHAIN_MODELS

    assert tuple(MODELS.names()) == HYDRAULIC_MODELS
    assert tuple(CHAIN_MODELS) == CHAIN_MODEL_NAMES
    choices = {f.name: f.metadata["flag"].choices for f in fields(CameraConfig)}
    assert choices["render_in"] == tuple(RENDER_IN) and choices["renderer"] == tuple(RENDERERS)
    assert {f.name: f.metadata["flag"].choices for f in fields(PhoneConfig)}["mapping"] == tuple(sorted(DIRECTIONS))
    assert set(GRASP_MODES) == {"constraint", "friction"}


def test_plugin_flags_carry_their_prefix_and_never_collide() -> None:
    seen = {name: "session" for name in flag_names(SessionConfig)}
    for selector, (registry, _) in PLUGIN_FIELDS.items():
        for plugin in registry.names():
            cls = registry.config_class(plugin)
            for flag in flag_names(cls) if cls is not None else ():
                assert flag not in seen, f"{flag} of {selector} {plugin} is also a flag of {seen[flag]}"
                seen[flag] = f"{selector} {plugin}"
                old = flag in {alias for _, _, f, _ in walk(cls) for alias in f.aliases}
                assert old or flag.startswith(PREFIXES[selector, plugin]), f"{flag} lacks its plugin's prefix"


def test_session_defaults_are_the_command_line_defaults() -> None:
    cfg = SessionConfig()
    assert (cfg.actuators, cfg.controller, cfg.control_hz, cfg.duration_s) == ("hydraulic", "damped", 200.0, 60.0)
    assert (cfg.safety.limit_margin_rad, cfg.safety.sigma_slow, cfg.safety.sigma_stop) == (0.01, 0.05, 0.01)

"""Sweep specs: the runs a TOML spec means, their keys, and the errors a wrong spec gets (no sessions run here)."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from app.core.errors import ConfigError
from app.tools.sweep.spec import InputFile, load_spec, parse_spec


def spec_of(tmp_path: Path, text: str):
    path = tmp_path / "s.toml"
    path.write_text(text)
    return load_spec(path)


def test_product_runs_in_axis_order_with_base_flags(tmp_path):
    spec = spec_of(tmp_path, """
[base]
world = "empty"
duration = 1.5
[axes]
resolver = ["seed", "dls"]
seed = [0, 1, 2]
""")
    assert spec.axes == ("resolver", "seed")
    assert [(r.value("resolver"), r.value("seed")) for r in spec.runs] == [
        ("seed", 0), ("seed", 1), ("seed", 2), ("dls", 0), ("dls", 1), ("dls", 2)]
    assert all(r.value("world") == "empty" and r.value("duration") == 1.5 for r in spec.runs)
    assert len({r.key for r in spec.runs}) == 6
    assert [t for t, _ in spec.runs[4].args()] == ["--world", "empty", "--duration", "1.5", "--resolver", "dls",
                                                   "--seed", "1"]


def test_keys_are_stable_and_follow_every_setting(tmp_path):
    text = '[base]\nworld = "empty"\n[axes]\nseed = [0, 1]\n'
    first, again = spec_of(tmp_path, text), spec_of(tmp_path, text)
    assert [r.key for r in first.runs] == [r.key for r in again.runs]
    moved = spec_of(tmp_path, '[axes]\nseed = [0, 1]\n[base]\nworld = "empty"\n')  # order of tables: same runs
    assert [r.key for r in moved.runs] == [r.key for r in first.runs]
    other = spec_of(tmp_path, '[base]\nworld = "pin_place"\n[axes]\nseed = [0, 1]\n')
    recorded = spec_of(tmp_path, '[sweep]\nrecord = true\n[base]\nworld = "empty"\n[axes]\nseed = [0, 1]\n')
    assert not {r.key for r in other.runs} & {r.key for r in first.runs}
    assert not {r.key for r in recorded.runs} & {r.key for r in first.runs}


def test_string_values_naming_files_become_input_files(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "h.toml").write_text("[fluid]\nbulk_modulus_pa = 1e8\n")
    (tmp_path / "b.toml").write_text("[fluid]\nbulk_modulus_pa = 2e8\n")
    spec = spec_of(tmp_path, '[axes]\nhydraulics-config = ["a/h.toml", "b.toml"]\n[base]\nurdf = "nowhere/arm.urdf"\n')
    files = [r.value("hydraulics-config") for r in spec.runs]
    assert all(isinstance(f, InputFile) for f in files)
    assert files[0].source == (tmp_path / "a" / "h.toml").resolve() and files[0].text == "a/h.toml"
    assert spec.runs[0].value("urdf") == "nowhere/arm.urdf"  # names no file: passed through as text
    assert spec.runs[0].args()[-2:] == [("--hydraulics-config", False), (files[0].relative, True)]
    assert files[0].relative != files[1].relative


def test_same_content_twice_is_rejected_and_a_changed_file_changes_the_key(tmp_path):
    (tmp_path / "x.toml").write_text("a = 1\n")
    (tmp_path / "y.toml").write_text("a = 1\n")
    with pytest.raises(ConfigError, match="runs 0 and 1 have the same settings"):
        spec_of(tmp_path, '[axes]\nhydraulics-config = ["x.toml", "y.toml"]\n')
    before = spec_of(tmp_path, '[axes]\nhydraulics-config = ["x.toml"]\n').runs[0].key
    (tmp_path / "x.toml").write_text("a = 2\n")
    assert spec_of(tmp_path, '[axes]\nhydraulics-config = ["x.toml"]\n').runs[0].key != before


def test_explicit_list_overrides_base_and_switches_and_lists_become_flags(tmp_path):
    spec = spec_of(tmp_path, """
[base]
resolver = "seed"
no-compact = true
[[runs]]
home = [0.0, 0.3, -0.2]
[[runs]]
resolver = "dls"
no-compact = false
""")
    assert spec.axes == ("home", "resolver", "no-compact")
    assert [t for t, _ in spec.runs[0].args()] == ["--resolver", "seed", "--no-compact", "--home", "0.0,0.3,-0.2"]
    assert [t for t, _ in spec.runs[1].args()] == ["--resolver", "dls"]
    assert spec.runs[0].value("no-compact") is True and spec.runs[1].value("home") is None


@pytest.mark.parametrize(("text", "message"), [
    ('[axes]\nseed = [0]\n[[runs]]\nseed = 1\n', "one of them"),
    ('[base]\nworld = "empty"\n', "one of them"),
    ('[axes]\nrecord = ["a.rrd"]\n', "reserved"),
    ('[base]\nmetrics_out = "m.json"\n[axes]\nseed = [0]\n', "reserved"),
    ('[base]\ndriver = "gamepad"\n[axes]\nseed = [0]\n', "choose one of: replay, scripted"),
    ('[base]\ndriver = "replay"\n[axes]\nseed = [0]\n', "replay-from"),
    ('[axes]\nseed = 3\n', "non-empty list"),
    ('[axes]\nseed = []\n', "non-empty list"),
    ('[base]\nseed = 1\n[axes]\nseed = [0]\n', "in one of them"),
    ('[axes]\nseed = [0, 0]\n', "same settings"),
    ('[axes]\n"Bad Flag" = [0]\n', "not a flag name"),
    ('[axis]\nseed = [0]\n', "unknown table"),
    ('[sweep]\nworkers = 2\n[axes]\nseed = [0]\n', "takes only: record, timeout_s"),
    ('[sweep]\ntimeout_s = -1\n[axes]\nseed = [0]\n', "positive"),
    ('[axes]\nseed = [{a = 1}]\n', "string, number, boolean"),
    ('[axes]\nseed = [0\n', "not valid TOML"),
])
def test_wrong_specs_say_what_to_fix(tmp_path, text, message):
    with pytest.raises(ConfigError, match=message):
        spec_of(tmp_path, text)


def test_unknown_session_flags_are_named_with_the_closest_valid_ones(tmp_path):
    spec = spec_of(tmp_path, '[axes]\ninject-dealy = [0, 50]\n')
    with pytest.raises(ConfigError, match="'inject-dealy' is not a session flag; did you mean: inject-delay"):
        spec.check_flags(["inject-delay", "inject-jitter", "seed", "record"])
    spec_of(tmp_path, '[axes]\ninject-delay = [0, 50]\n').check_flags(["inject-delay"])


def test_example_spec_parses(tmp_path):
    root = Path(__file__).resolve().parent.parent
    spec = load_spec(root / "docs" / "examples" / "sweep.toml")
    assert len(spec.runs) > 1 and spec.axes
    assert any(isinstance(v, InputFile) for r in spec.runs for _, v in r.settings)
    assert parse_spec(tomllib.loads((root / "docs" / "examples" / "sweep.toml").read_text()),
                      root / "docs" / "examples" / "sweep.toml").runs == spec.runs

"""Loading and validating gamepad mapping files (schema: :mod:`drivers.gamepad.mapping`, ``mk2.toml``).

Every refusal is a ConfigError naming the file, the line of the offending key and the reason, with the
valid choices where there is a list of them.
"""

from __future__ import annotations

import itertools
import re
import tomllib
from pathlib import Path

from app.core.errors import ConfigError, UnknownNameError
from drivers.gamepad.mapping import (
    ACTIONS,
    BUTTONS,
    DEADMAN_CONTROLS,
    LAYERS,
    SECTIONS,
    SHIPPED_DIR,
    STICKS,
    TRIGGERS,
    Binding,
    Mapping,
    shipped_mappings,
)
from drivers.gamepad.signal import Bands


def resolve_mapping_path(name_or_path: str) -> Path:
    """A shipped mapping name (``mk2``, ``mk1``) or a path to a TOML file -> the file to load."""
    if name_or_path in shipped_mappings():
        return SHIPPED_DIR / f"{name_or_path}.toml"
    path = Path(name_or_path).expanduser()
    if path.is_file():
        return path
    raise UnknownNameError("gamepad mapping (a shipped name or an existing .toml file)", name_or_path,
                           shipped_mappings())


def load_mapping(name_or_path: str) -> Mapping:
    """Load and validate a mapping; a malformed file raises ConfigError naming the file, line and reason."""
    path = resolve_mapping_path(name_or_path)
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path} is not a mapping: not UTF-8 text at byte {exc.start}; pass a TOML mapping "
                          "file") from None
    except OSError as exc:
        raise ConfigError(f"{path} cannot be read ({exc.strerror or exc}); pass a TOML mapping file") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        found = re.search(r"at line (\d+)", str(exc))
        raise ConfigError(f"{path}:{found.group(1) if found else '?'}: malformed TOML: {exc}") from None
    return _Parser(path, text, data).mapping()


class _Parser:
    """Validation of one parsed file; every error names the line of the offending key."""

    def __init__(self, path: Path, text: str, data: dict) -> None:
        self.path, self.lines, self.data = path, text.splitlines(), data

    def fail(self, table: str, key: str, reason: str) -> ConfigError:
        return ConfigError(f"{self.path}:{self._line(table, key)}: [{table}] {key}: {reason}" if table
                           else f"{self.path}:{self._line('', key)}: {key}: {reason}")

    def _line(self, table: str, key: str) -> int | str:
        current, header = "", None
        for number, line in enumerate(self.lines, start=1):
            stripped = line.split("#", 1)[0].strip()
            if stripped.startswith("["):
                current = stripped.strip("[] ")
                if current == table and header is None:
                    header = number
            elif current == table and re.match(rf"{re.escape(key)}\s*=", stripped):
                return number
        return header if header is not None else "?"

    def table(self, name: str) -> dict:
        value = self.data.get(name, {})
        if not isinstance(value, dict):
            raise self.fail("", name, "must be a table")
        for key in value:
            if key not in SECTIONS[name]:
                raise self.fail(name, key, f"unknown key; valid keys: {', '.join(SECTIONS[name])}")
        return value

    def control(self, table: str, key: str, value: object, valid: tuple[str, ...]) -> str:
        if value not in valid:
            raise self.fail(table, key, f"{value!r} is not usable here; choose one of: {', '.join(valid)}")
        return str(value)

    def binding(self, table: str, key: str, value: object) -> Binding:
        if not isinstance(value, dict):
            raise self.fail(table, key, "must be an inline table like { axis = \"rightx\", sign = 1 }")
        allowed = ("axis", "sign", "plus", "minus", "layer")
        for sub in value:
            if sub not in allowed:
                raise self.fail(table, key, f"unknown field {sub!r}; valid fields: {', '.join(allowed)}")
        layer = self.control(table, key, value.get("layer", "any"), LAYERS)
        if "axis" in value:
            if "plus" in value or "minus" in value:
                raise self.fail(table, key, "use either axis (with sign) or plus / minus, not both")
            sign = value.get("sign", 1)
            if sign not in (1, -1):
                raise self.fail(table, key, f"sign must be 1 or -1, got {sign!r}")
            return Binding(axis=self.control(table, key, value["axis"], STICKS), sign=float(sign), layer=layer)
        if "plus" not in value and "minus" not in value:
            raise self.fail(table, key, "needs axis = STICK or plus / minus = TRIGGER or BUTTON")
        if "sign" in value:
            raise self.fail(table, key, "sign applies to axis bindings; swap plus and minus instead")
        half = (*TRIGGERS, *BUTTONS)
        return Binding(plus=self.control(table, key, value.get("plus", ""), ("", *half)),
                       minus=self.control(table, key, value.get("minus", ""), ("", *half)), layer=layer)

    def number(self, table: str, key: str, value: object) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(table, key, f"must be a number, got {value!r}")
        return float(value)

    def mapping(self) -> Mapping:
        for key in self.data:
            if key not in SECTIONS:
                raise self.fail("", key, f"unknown section; valid sections: {', '.join(SECTIONS)}")
        bands_t = self.table("bands")
        try:
            bands = Bands(**{k: self.number("bands", k, v) for k, v in bands_t.items()})
        except ConfigError as exc:
            raise self.fail("bands", next(iter(bands_t), "deadband"), str(exc)) from None
        twist = {k: self.binding("twist", k, v) for k, v in self.table("twist").items()}
        jog_t = self.table("joint_jog")
        for key in SECTIONS["joint_jog"]:
            if key not in jog_t:
                raise self.fail("joint_jog", key, "is required")
        jog = self.binding("joint_jog", "jog", jog_t["jog"])
        selects = {k: self.control("joint_jog", k, jog_t[k], (*BUTTONS, *TRIGGERS))
                   for k in ("next_joint", "prev_joint")}
        buttons = self.buttons()
        steps, start = self.speed()
        feedback_t = self.table("feedback")
        contact = self.number("feedback", "contact", feedback_t.get("contact", 0.5))
        gain = self.number("feedback", "limit_gain", feedback_t.get("limit_gain", 1.0))
        if not (0 <= contact <= 1 and 0 <= gain <= 1):
            raise self.fail("feedback", "contact", f"contact and limit_gain must lie in [0, 1], got {contact}, {gain}")
        self._check_layers(twist, buttons)
        self._check_conflicts(twist, jog, selects, buttons)
        return Mapping(self.path.stem, self.path, str(self.data.get("description", "")), bands, twist, jog,
                       selects["next_joint"], selects["prev_joint"], buttons, steps, start, contact, gain)

    def buttons(self) -> dict[str, str]:
        table = self.table("buttons")
        out: dict[str, str] = {}
        for action in (*ACTIONS, "layer"):
            if action not in table:
                if action == "layer":
                    continue
                raise self.fail("buttons", action, "is required")
            valid = DEADMAN_CONTROLS if action == "deadman" else (*BUTTONS, *TRIGGERS)
            out[action] = self.control("buttons", action, table[action], valid)
        for action, control in out.items():
            if list(out.values()).count(control) > 1:
                raise self.fail("buttons", action, f"{control!r} is bound to more than one action")
        return out

    def speed(self) -> tuple[tuple[float, ...], float]:
        table = self.table("speed")
        raw = table.get("steps", [0.1, 0.25, 0.5, 0.75, 1.0])
        if not isinstance(raw, list) or not raw:
            raise self.fail("speed", "steps", f"must be a list of speed scales in (0, 1], got {raw!r}")
        steps = tuple(self.number("speed", "steps", s) for s in raw)
        if any(not 0 < s <= 1 for s in steps) or any(b <= a for a, b in itertools.pairwise(steps)):
            raise self.fail("speed", "steps", f"must be increasing speed scales in (0, 1], got {raw!r}")
        start = self.number("speed", "start", table.get("start", steps[len(steps) // 2]))
        if start not in steps:
            raise self.fail("speed", "start", f"must be one of the steps {list(steps)}, got {start}")
        return steps, start

    def _check_layers(self, twist: dict[str, Binding], buttons: dict[str, str]) -> None:
        layered = [k for k, b in twist.items() if b.layer != "any"]
        if layered and "layer" not in buttons:
            raise self.fail("twist", layered[0], "uses a layer but [buttons] has no layer button to switch it")
        if "layer" in buttons and not any(twist[k].layer == "alt" for k in layered):
            raise self.fail("buttons", "layer", "is set but no [twist] binding uses layer = \"alt\"")

    def _check_conflicts(self, twist: dict[str, Binding], jog: Binding, selects: dict[str, str],
                         buttons: dict[str, str]) -> None:
        """No input may do two things at once (actions are always live; axes per mode and layer)."""
        scopes = {f"twist/{layer}": [(k, b) for k, b in twist.items() if b.layer in ("any", layer)]
                  for layer in ("main", "alt")}
        scopes["joint_jog"] = [("jog", jog), *((k, Binding(plus=v)) for k, v in selects.items())]
        for scope, bindings in scopes.items():
            used: dict[str, str] = {control: f"[buttons] {action}" for action, control in buttons.items()}
            for key, binding in bindings:
                table = "joint_jog" if scope == "joint_jog" else "twist"
                for control in binding.controls():
                    if control in used and used[control] != f"[{table}] {key}":
                        raise self.fail(table, key, f"{control!r} is already used by {used[control]}")
                    used[control] = f"[{table}] {key}"

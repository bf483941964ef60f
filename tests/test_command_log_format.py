"""A damaged command log is a one-line error naming the file and line, never a traceback."""

from __future__ import annotations

import json

import pytest

from app.core.command_log import FORMAT, VERSION, read_log
from app.core.errors import ConfigError

HEADER = json.dumps({"format": FORMAT, "version": VERSION, "loop_hz": 100.0, "joints": 7})
GOOD = json.dumps({"t": 0.0, "c": {"ts": 0.0, "enable": True}})


def _log(tmp_path, *lines: str | bytes):
    path = tmp_path / "s.commands.jsonl"
    path.write_bytes(b"\n".join(x if isinstance(x, bytes) else x.encode() for x in lines) + b"\n")
    return path


@pytest.mark.parametrize(("lines", "message"), [
    ((b"\xff\xfe garbage",), "not UTF-8"),
    (("[1, 2]",), "is not format"),
    ((HEADER, "{}", GOOD), r"s.commands.jsonl:2: not a command line"),
    ((HEADER, '{"t": 0, "c": {"ts": 0, "twist": [1, 2]}}', GOOD), ":2: not a command line"),
    ((HEADER, '{"t": "x", "c": {}}', GOOD), ":2: not a command line"),
    ((HEADER, "[]", GOOD), ":2: not a command line"),
    ((HEADER, "nonsense", GOOD), ":2: not a JSON line"),
])
def test_damage_is_named(tmp_path, lines, message) -> None:
    with pytest.raises(ConfigError, match=message):
        read_log(_log(tmp_path, *lines))


def test_a_good_log_with_a_torn_last_line_reads(tmp_path) -> None:
    log = read_log(_log(tmp_path, HEADER, GOOD, GOOD, '{"t": 0.02, "c"'))
    assert len(log.commands) == 2 and log.commands[0].enable

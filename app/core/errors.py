"""The project's error hierarchy: every error derives from :class:`HmmError` and says what to do."""

from __future__ import annotations

from collections.abc import Iterable


class HmmError(Exception):
    """Base class of every error this simulator raises on purpose."""


class ConfigError(HmmError, ValueError):
    """A configuration value, CLI flag or file is invalid; the message names the value and the fix."""


class UnknownNameError(ConfigError):
    """A registry lookup failed; the message lists the valid names."""

    def __init__(self, kind: str, name: str, valid: Iterable[str]) -> None:
        self.kind, self.name, self.valid = kind, name, sorted(valid)
        super().__init__(f"unknown {kind} {name!r}; choose one of: {', '.join(self.valid)}")


class CommandError(HmmError, ValueError):
    """An OperatorCommand (or a value it was built from) is out of range, non-finite or the wrong shape."""


class ModelError(HmmError):
    """A URDF cannot serve as an arm: no serial chain to the named link, too few joints, bad limits."""


class DriverError(HmmError):
    """An operator-interface driver cannot connect or has failed; the message says what to check."""


class OutputError(HmmError):
    """An output (recording, command log, metrics) stopped being writable mid-run (a full disk, a file-size
    limit, an I/O error); the message names the flag, the cause and what was kept."""


class DisplayError(HmmError):
    """Interactive mode was asked for on a machine without a display."""


class ConformanceError(HmmError, AssertionError):
    """A plugin breaks its family's contract (``drivers.conformance``, ``worlds.conformance``); the message names
    the rule and the fix. An AssertionError too, so test runners report it as a failed check."""

"""OperatorCommand validation: bad input is rejected at construction with a clear error."""

from __future__ import annotations

import math

import numpy as np
import pytest

from app.core.command import Frame, Mode, OperatorCommand, stop_command
from app.core.errors import CommandError


@pytest.mark.parametrize(("fields", "message"), [
    ({"twist": (math.nan, 0, 0, 0, 0, 0)}, "twist must be finite"),
    ({"twist": (0, math.inf, 0, 0, 0, 0)}, "twist must be finite"),
    ({"twist": (0, 0, 0, 0, 0)}, r"shape \(6,\)"),
    ({"twist": [[0.0] * 6]}, r"shape \(6,\)"),
    ({"twist": (1.5, 0, 0, 0, 0, 0)}, r"\[-1.0, 1.0\]"),
    ({"twist": "forward"}, "sequence of numbers"),
    ({"speed_scale": 1.2}, r"speed_scale must lie in \[0, 1\]"),
    ({"speed_scale": math.nan}, "speed_scale"),
    ({"mode": "fly"}, "mode must be one of twist, joint_jog, joint_position"),
    ({"frame": "camera"}, "frame must be one of base, tool"),
    ({"mode": Mode.JOINT_JOG}, "needs jog"),
    ({"mode": Mode.JOINT_POSITION}, "needs joint_targets"),
    ({"mode": Mode.JOINT_POSITION, "joint_targets": (0.0, math.nan)}, "joint_targets must be finite"),
    ({"mode": Mode.JOINT_JOG, "jog": (0.0, 2.0)}, "jog components"),
    ({"enable": 1}, "enable must be a bool"),
])
def test_rejects_bad_fields(fields: dict, message: str) -> None:
    with pytest.raises(CommandError, match=message):
        OperatorCommand(timestamp_s=0.0, **fields)


def test_rejects_non_finite_timestamp() -> None:
    with pytest.raises(CommandError, match="timestamp_s"):
        OperatorCommand(timestamp_s=math.inf)


def test_is_frozen_and_normalises_types() -> None:
    cmd = OperatorCommand(timestamp_s=1.0, enable=True, twist=np.array([0.5, 0, 0, 0, 0, -1.0]), frame="tool")
    assert cmd.frame is Frame.TOOL and isinstance(cmd.twist, tuple)
    with pytest.raises(AttributeError):
        cmd.enable = False  # type: ignore[misc]


def test_physical_twist_keeps_the_operator_speed() -> None:
    cmd = OperatorCommand(timestamp_s=0.0, twist=(1, 0, -0.5, 0, 0, 1), speed_scale=0.5)
    np.testing.assert_allclose(cmd.physical_twist(0.2, 0.4), [0.1, 0, -0.05, 0, 0, 0.2])


def test_stop_command_means_no_motion() -> None:
    cmd = stop_command(3.0)
    assert not cmd.enable and cmd.timestamp_s == 3.0

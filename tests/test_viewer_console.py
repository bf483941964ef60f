"""The operator console's layout, drawn offscreen (SDL dummy video): camera tiles span the window, the age label
over a picture sits on a dark box (readable on a light sky), and no status line runs into the joint-bar column."""

from __future__ import annotations

import numpy as np
import pytest

from app.core.config import SessionConfig
from app.operator.cameras import CameraHook, CameraSettings
from app.operator.cameras.render import LoopRenderer
from app.operator.console import ConsoleHook
from app.operator.console_window import BG, STATUS_W, ConsoleLayout
from app.session.loop import Session


@pytest.mark.parametrize("n_cams", [0, 1, 2, 3, 4])
def test_the_tiles_fill_the_width_and_the_columns_do_not_meet(n_cams: int) -> None:
    lay = ConsoleLayout.fit(n_cams, n_joints=8, strip=False)
    assert lay.tile[0] * 3 == lay.tile[1] * 4  # 4:3 pictures, not stretched
    if n_cams:
        covered = n_cams * lay.tile[0]
        assert covered <= lay.width and covered >= 0.85 * lay.width  # no empty third beside the pictures
    assert lay.bars_x >= STATUS_W and lay.bars_x + 320 <= lay.width  # bar name (120) + bar (200) fit
    assert lay.height == lay.status_y + max(2 * 46 + 5 * 24, 18 * 8) + 20  # no empty band at the bottom
    assert ConsoleLayout.fit(n_cams, 8, strip=True).height == lay.height + 120  # the driver's strip, if it draws


def test_labels_are_readable_and_lines_stay_in_their_column() -> None:
    cams = CameraHook(CameraSettings(("head", "tool"), render_in="loop"), renderer_factory=lambda: LoopRenderer("tiny"))
    console = ConsoleHook(cams, refresh_hz=1000.0)
    with Session(SessionConfig(world="pin_place", actuators="ideal", duration_s=None, headless=False),
                 hooks=[cams, console]) as session:
        for _ in range(30):
            session.tick()
        screen, lay = console.screen, console.layout
        assert screen.get_size() == (lay.width, lay.height)
        # the label box over the head camera's sky: dark, though the sky beside it is light
        box = np.array(tuple(screen.get_at((lay.tiles_x + 6, 4)))[:3])
        sky = np.array(tuple(screen.get_at((lay.tiles_x + lay.tile[0] - 10, 4)))[:3])
        assert box.mean() < 90 < sky.mean(), (box, sky)
        # nothing drawn between the status column and the joint bars
        gap = {tuple(screen.get_at((x, y)))[:3] for x in range(STATUS_W - 8, lay.bars_x, 2)
               for y in range(lay.status_y, lay.height - lay.strip_h, 2)}
        assert gap == {BG}, gap
        cut = console._fit("outside limits: " + ", ".join(session.robot.joint_names), 200)
        assert cut.endswith("...") and console.font.size(cut)[0] <= 200

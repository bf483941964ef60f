"""The keyboard driver through real pygame events (SDL dummy video driver)."""

from __future__ import annotations

import pygame
import pytest

from app.core.command import Frame, Gripper
from drivers.keyboard import KeyboardDriver


@pytest.fixture
def keyboard():
    driver = KeyboardDriver()
    driver.connect()
    yield driver
    driver.disconnect()


def _press(key: int, down: bool = True) -> None:
    pygame.event.post(pygame.event.Event(pygame.KEYDOWN if down else pygame.KEYUP, key=key, mod=0))


def test_keys_move_the_right_axes_only_with_the_dead_man(keyboard: KeyboardDriver) -> None:
    _press(pygame.K_w)
    cmd = keyboard.poll(0.0, None)
    assert cmd.twist == (0.0, 1.0, 0.0, 0.0, 0.0, 0.0) and not cmd.enable
    _press(pygame.K_SPACE)
    _press(pygame.K_j)
    cmd = keyboard.poll(0.01, None)
    assert cmd.enable and cmd.twist == (0.0, 1.0, 0.0, 0.0, 0.0, -1.0)
    _press(pygame.K_w, down=False)
    _press(pygame.K_SPACE, down=False)
    cmd = keyboard.poll(0.02, None)
    assert not cmd.enable and cmd.twist == (0.0, 0.0, 0.0, 0.0, 0.0, -1.0)


def test_toggles_and_speed(keyboard: KeyboardDriver) -> None:
    _press(pygame.K_g)
    _press(pygame.K_t)
    _press(pygame.K_EQUALS)
    cmd = keyboard.poll(0.0, None)
    assert cmd.gripper is Gripper.CLOSE and cmd.frame is Frame.TOOL and cmd.speed_scale == pytest.approx(0.6)
    _press(pygame.K_g)
    _press(pygame.K_t)
    for _ in range(9):
        _press(pygame.K_MINUS)
    cmd = keyboard.poll(0.01, None)
    assert cmd.gripper is Gripper.OPEN and cmd.frame is Frame.BASE and cmd.speed_scale == pytest.approx(0.1)

"""Shared test fixtures: headless SDL, and drivers that emit fixed commands through the real Driver contract."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pybullet_data
import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

from app.core.command import OperatorCommand
from app.core.observation import Observation
from drivers.base import Driver, Health, HealthState

ROOT = Path(__file__).resolve().parent.parent
HMM_URDF = ROOT / "urdf" / "hmm_arm.urdf"
RAIL_URDF = ROOT / "urdf" / "hmm_arm_rail.urdf"
IIWA_URDF = Path(pybullet_data.getDataPath()) / "kuka_iiwa" / "model.urdf"
ARMS = {"hmm_arm": (HMM_URDF, "tool"), "iiwa": (IIWA_URDF, "lbr_iiwa_link_7")}


class ConstantDriver(Driver):
    """Emits the same command every poll (restamped with the loop's clock): a stick held still."""

    name = "constant"

    def __init__(self, **fields: object) -> None:
        self.fields = fields
        self.connected = False

    def connect(self) -> None:
        self.connected = True

    def disconnect(self) -> None:
        self.connected = False

    @property
    def health(self) -> Health:
        return Health(HealthState.OK if self.connected else HealthState.DISCONNECTED)

    def poll(self, now_s: float, obs: Observation | None) -> OperatorCommand | None:
        return OperatorCommand(timestamp_s=now_s, **self.fields)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)

"""Status lights (seed Tables 2 and 3) as state machines, driven through a real session by a driver whose
dead-man, e-stop, health and faults the test controls; the feedback the driver gets; and their recording."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from app.core.command import OperatorCommand
from app.core.config import SessionConfig
from app.core.errors import DriverError
from app.core.feedback import Feedback
from app.session.lights import (
    INTERFACE_STATES,
    MANIPULATOR_STATES,
    InterfaceLightMachine,
    Light,
    LightInputs,
    LightsConfig,
    ManipulatorLightMachine,
    StatusLights,
)
from app.session.loop import Session
from drivers.base import Driver, Health, HealthState


class Panel(Driver):
    """An operator panel the test sets by hand: dead-man, a stick deflection, e-stop, health, a fault."""

    name = "panel"

    def __init__(self) -> None:
        self.deadman, self.estopped, self.raise_next = False, False, None
        self.state = HealthState.OK
        self.connected = False
        self.feedback: list[Feedback] = []

    def connect(self) -> None:
        self.connected = True

    def disconnect(self) -> None:
        self.connected = False

    @property
    def health(self) -> Health:
        if not self.connected:
            return Health(HealthState.DISCONNECTED)
        return Health(HealthState.FAULT, "e-stop latched") if self.estopped else Health(self.state)

    def send_feedback(self, feedback: Feedback) -> None:
        self.feedback.append(feedback)

    def poll(self, now_s: float, obs: object) -> OperatorCommand | None:
        if self.raise_next is not None:
            exc, self.raise_next = self.raise_next, None
            raise exc
        active = self.deadman and not self.estopped and self.state is HealthState.OK
        return OperatorCommand(timestamp_s=now_s, enable=active, twist=(0.3, 0, 0, 0, 0, 0) if active else (0.0,) * 6)


def _states(lights: StatusLights) -> tuple[Light, Light]:
    return lights.interface.state, lights.manipulator.state


def test_every_state_event_pair_is_in_the_tables() -> None:
    for machine, states, events in ((InterfaceLightMachine, INTERFACE_STATES, ("disconnect", "fault", "actuate",
                                                                               "idle")),
                                    (ManipulatorLightMachine, MANIPULATOR_STATES, ("error", "active", "rest"))):
        assert set(machine.TABLE) == set(itertools.product(states, events))


def test_lights_follow_deadman_estop_fault_and_valves_in_a_session() -> None:
    panel = Panel()
    cfg = SessionConfig(actuators="ideal", duration_s=None)
    with Session(cfg, driver=panel, lights=LightsConfig(fault_hold_s=0.05)) as session:
        lights = session.lights

        def run(ticks: int = 3) -> tuple[Light, Light]:
            for _ in range(ticks):
                session.tick()
            return _states(lights)

        assert run() == (Light.ON, Light.ON)  # Table 2 green, Table 3 blue: active, nothing published
        assert lights.colour("interface")[0] == "green" and lights.colour("manipulator")[0] == "blue"
        panel.deadman = True
        assert run() == (Light.ACTUATED, Light.ACTIVE)  # orange / amber: publishing, valves open
        assert lights.colour("interface")[0] == "orange" and lights.colour("manipulator")[0] == "amber"
        panel.estopped = True
        assert run() == (Light.FAULT, Light.ERROR)
        assert lights.colour("manipulator")[0] == "red" and lights.reason["manipulator"] == "e-stop"
        panel.estopped = False  # reset with the dead-man still held: the interface latches until release
        assert run()[0] is Light.FAULT
        panel.deadman = False
        assert run() == (Light.ON, Light.ON)
        panel.raise_next = RuntimeError("cable pulled")  # the driver raises once: a fault for that tick, then on
        session.tick()
        assert lights.interface.state is Light.FAULT
        assert run(1)[0] is Light.ON
        panel.raise_next = DriverError("device lost: check the cable")  # a DriverError is a fault, not a rejection
        session.tick()
        assert lights.interface.state is Light.FAULT and panel.feedback[-1].fault
        assert run(1)[0] is Light.ON
        panel.state = HealthState.STALE  # the driver's watchdog tripped
        assert run()[0] is Light.FAULT
        panel.state = HealthState.OK
        assert run()[0] is Light.ON
        session.event("overload", "elbow: load pressure exceeds supply")  # an actuator fault event
        assert run(1)[1] is Light.ERROR
        assert "overload" in lights.reason["manipulator"]
        assert run(10)[1] is Light.ON  # cleared fault_hold_s after the event, valves closed
        panel.disconnect()
        assert run(1)[0] is Light.OFF
        panel.connect()
        metrics = session.summary(1.0, "test")
    assert metrics["lights"]["transitions"] == 17  # every change above, in and out
    assert set(metrics["lights"]["interface_s"]) == {"on", "actuated", "fault", "off"}
    assert metrics["driver_errors"] == 2 and metrics["rejected_commands"] == 0


@pytest.mark.parametrize(("start", "inputs", "expected"), [
    (Light.ERROR, LightInputs(HealthState.OK, valves_active=True), Light.ERROR),  # clears only at rest
    (Light.ERROR, LightInputs(HealthState.OK), Light.ON),
    (Light.ACTIVE, LightInputs(HealthState.OK, joint_error="outside limits: elbow"), Light.ERROR),
    (Light.OFF, LightInputs(HealthState.OK, valves_active=True), Light.ACTIVE),
])
def test_manipulator_error_latches_until_the_valves_rest(start: Light, inputs: LightInputs,
                                                         expected: Light) -> None:
    machine = ManipulatorLightMachine()
    machine.state = start
    machine.step(inputs)
    assert machine.state is expected


def test_joint_state_outside_its_limits_is_an_error() -> None:
    exact = LightsConfig(limit_tolerance_rad=0.0)
    with Session(SessionConfig(actuators="ideal", duration_s=None), driver=Panel(), lights=exact) as session:
        lights = session.lights
        q = session.robot.home.copy()
        q[3] = session.robot.upper[3]  # at the elbow's limit: fine
        session.teleport(q)
        session.tick()
        assert lights.manipulator.state is Light.ON
        session.sim.reset_arm(q + np.eye(session.robot.n)[3] * 0.05)  # pushed past it (e.g. by a collision)
        session.tick()
        assert lights.manipulator.state is Light.ERROR and "elbow" in lights.reason["manipulator"]


def test_lights_are_recorded_with_state_name_and_colour(tmp_path) -> None:
    from rerun.chunk import RrdReader

    from app.recording.read import read_series

    panel = Panel()
    rrd = tmp_path / "lights.rrd"
    with Session(SessionConfig(actuators="ideal", duration_s=None, record_path=rrd), driver=panel) as session:
        for deadman in (False, True, False):
            panel.deadman = deadman
            for _ in range(20):
                session.tick()
    texts, rows = {}, {}
    for chunk in RrdReader(rrd).stream():
        if not chunk.entity_path.startswith("/telemetry/lights/"):
            continue
        batch = chunk.to_record_batch()
        name = chunk.entity_path.rsplit("/", 1)[1]
        if "TextLog:text" in batch.schema.names:
            texts.setdefault(name, []).extend(t[0] for t in batch.column("TextLog:text").to_pylist() if t)
    for path, (times, _) in read_series(rrd, ("/telemetry/lights/interface", "/telemetry/lights/manipulator")).items():
        rows[path.rsplit("/", 1)[1]] = len(times)
    assert rows == {"interface": 60, "manipulator": 60}  # one state index per tick
    assert [t.split(":")[0] for t in texts["interface"][:3]] == ["on (green)", "actuated (orange)", "on (green)"]
    assert [t.split(":")[0] for t in texts["manipulator"][:3]] == ["on (blue)", "active (amber)", "on (blue)"]


def test_console_shows_both_lights_and_the_camera_view() -> None:
    from app.operator.cameras import CameraHook, CameraSettings
    from app.operator.cameras.render import LoopRenderer
    from app.operator.console import ConsoleHook
    from app.operator.console_window import TILE

    panel = Panel()
    cams = CameraHook(CameraSettings(("head",), render_in="loop"), renderer_factory=lambda: LoopRenderer("tiny"))
    console = ConsoleHook(cams, refresh_hz=1000.0)
    cfg = SessionConfig(actuators="ideal", duration_s=None, headless=False)
    with Session(cfg, driver=panel, hooks=[cams, console]) as session:
        lights = session.lights
        panel.deadman = True
        for _ in range(3):
            session.tick()
        screen = console.screen
        y = console._status_y
        assert tuple(screen.get_at((26, y + 16)))[:3] == lights.colour("interface")[1] == (255, 140, 0)
        assert tuple(screen.get_at((26, y + 46 + 16)))[:3] == lights.colour("manipulator")[1] == (255, 191, 0)
        tile = np.array([tuple(screen.get_at((x, yy)))[:3] for x in range(0, TILE[0], 16)
                         for yy in range(20, TILE[1], 16)])
        assert tile.std() > 10  # the head camera's picture, not an empty tile
        assert console.redraws == 3


def test_a_recorded_video_cameras_console_tile_is_the_rendered_picture(tmp_path) -> None:
    from app.operator.cameras import CameraHook, CameraSettings
    from app.operator.cameras.render import LoopRenderer
    from app.operator.console import ConsoleHook
    from app.operator.console_window import TILE

    cams = CameraHook(CameraSettings(("head",), render_in="loop"), renderer_factory=lambda: LoopRenderer("tiny"))
    console = ConsoleHook(cams, refresh_hz=1000.0)
    cfg = SessionConfig(actuators="ideal", duration_s=None, headless=False, record_path=tmp_path / "v.rrd")
    with Session(cfg, driver=Panel(), hooks=[cams, console]) as session:
        for _ in range(3):
            session.tick()
        rgb, _ = cams.latest_rgb["head"]  # recorded as video: the render sent RGB beside the JPEG
        assert rgb.shape == (TILE[1], TILE[0], 3)
        import pygame

        w, h = console.layout.tile
        scaled = pygame.transform.smoothscale(pygame.image.frombuffer(rgb.tobytes(), TILE, "RGB"), (w, h))
        x0 = console.layout.tiles_x  # the camera tiles' left edge
        points = [(x, y) for x in range(40, w, 37) for y in range(60, h, 29)]
        shown = np.array([tuple(console.screen.get_at((x0 + x, y)))[:3] for x, y in points])
        drawn = np.array([tuple(scaled.get_at((x, y)))[:3] for x, y in points])
        assert np.array_equal(shown, drawn)  # the exact pixels: no JPEG round trip

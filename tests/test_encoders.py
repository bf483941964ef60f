"""10-bit absolute encoders: tick range, zero at 512, quantisation, LSB jitter, wrap-around, speed from readings."""

from __future__ import annotations

import math

import numpy as np
import pytest

from app.actuation.encoders import EncoderReader, Encoders
from app.core.errors import ConfigError

LSB = 2 * math.pi / 1024


def test_ticks_span_0_to_1023_with_512_at_the_joints_zero() -> None:
    enc = Encoders(5, np.random.default_rng(0), jitter_lsb_std=0.0)
    ticks = enc.read(np.array([0.0, -math.pi, math.pi - 1e-9, 0.5 * LSB + 1e-9, -3.2]))
    assert ticks.dtype == np.int64 and np.all((ticks >= 0) & (ticks <= 1023))
    assert ticks[0] == 512 and ticks[1] == 0 and ticks[2] == 0  # +-pi is the same absolute reading
    assert ticks[3] == 513
    assert ticks[4] == round(-3.2 / LSB + 512) + 1024  # -3.2 rad wraps below 0 to the top of the range


def test_readings_are_quantised_to_one_lsb() -> None:
    enc = Encoders(1, np.random.default_rng(0), jitter_lsb_std=0.0)
    q = np.linspace(-1.0, 1.0, 2001)
    decoded = np.array([enc.decode(enc.read(np.array([v])))[0] for v in q])
    assert np.max(np.abs(decoded - q)) <= 0.5 * LSB + 1e-12
    assert len(np.unique(decoded)) == pytest.approx(2.0 / LSB, abs=2)


def test_jitter_flickers_by_one_to_two_lsb_and_is_seeded() -> None:
    q = np.full(7, 0.3 + 0.25 * LSB)
    a = np.array([Encoders(7, np.random.default_rng(3)).read(q) for _ in range(1)])
    enc = Encoders(7, np.random.default_rng(3))
    readings = np.array([enc.read(q) for _ in range(4000)])
    assert np.array_equal(readings[0], a[0])  # same seed, same readings
    error = readings - (q / LSB + 512)
    assert np.mean(readings != readings[0]) > 0.1  # the reading flickers ...
    assert np.mean(np.abs(error) <= 1.0) > 0.85 and np.mean(np.abs(error) <= 2.0) > 0.99  # by 1-2 LSB
    assert np.max(np.abs(error)) <= 3.0  # never more than ~0.3 % of a revolution
    assert 0.5 < np.std(error) < 0.8  # the 0.5 LSB noise plus quantisation


def test_reader_follows_a_joint_through_the_1023_to_0_wrap() -> None:
    enc = Encoders(1, np.random.default_rng(0), jitter_lsb_std=0.0)
    dt, speed = 1e-3, 2.0
    reader = EncoderReader(enc, dt, window_s=0.02)
    q0 = math.pi - 0.1
    reader.reset(enc.read(np.array([q0])))
    angles, speeds, ticks = [], [], []
    for i in range(1, 201):
        t = enc.read(np.array([q0 + speed * dt * i]))
        angle, est = reader.update(t)
        angles.append(angle[0]), speeds.append(est[0]), ticks.append(t[0])
    assert min(ticks) < 10 and max(ticks) > 1010  # it did wrap
    assert angles[-1] == pytest.approx(q0 + speed * 0.2, abs=LSB)  # unwrapped, past pi
    assert np.all(np.abs(np.array(speeds[30:]) - speed) < 0.1 * speed)  # no spike at the wrap


def test_speed_comes_from_readings_and_is_smooth_with_jitter() -> None:
    enc = Encoders(1, np.random.default_rng(1))
    reader = EncoderReader(enc, 1e-3, window_s=0.05)
    reader.reset(enc.read(np.zeros(1)))
    est = [reader.update(enc.read(np.array([0.3 * 1e-3 * i])))[1][0] for i in range(1, 400)]
    tail = np.array(est[100:])
    assert abs(tail.mean() - 0.3) < 0.01 and tail.std() < 0.05  # vs 6 rad/s for a raw 1 ms difference


def test_encoder_arguments_are_validated() -> None:
    with pytest.raises(ConfigError, match="bits"):
        Encoders(1, np.random.default_rng(0), bits=40)
    with pytest.raises(ConfigError, match="zero_tick"):
        Encoders(1, np.random.default_rng(0), zero_tick=1024)
    with pytest.raises(ConfigError, match="jitter"):
        Encoders(1, np.random.default_rng(0), jitter_lsb_std=-1)

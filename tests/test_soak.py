"""The soak benchmark (``python main.py bench soak``): its random operator and a short run of it."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from app.core.observation import Observation
from app.tools.bench import BENCHMARKS
from app.tools.bench.soak import RandomWalkOperator, main


def _obs(position: np.ndarray) -> Observation:
    return Observation(time_s=0.0, q=np.zeros(7), qd=np.zeros(7), tool_position=position, tool_rotation=np.eye(3))


def test_the_random_operator_is_seeded_presses_and_releases_and_stays_in_range() -> None:
    runs = []
    for _ in range(2):
        op = RandomWalkOperator(seed=5)
        op.connect()
        runs.append([op.poll(0.01 * k, _obs(np.array([0.5, 0.0, 1.0]))) for k in range(3000)])
    assert runs[0] == runs[1]
    enables = [c.enable for c in runs[0]]
    assert sum(a != b for a, b in itertools.pairwise(enables)) >= 5  # presses and releases
    assert all(max(abs(v) for v in c.twist) <= 1.0 for c in runs[0])


def test_the_random_operator_pulls_the_tool_back_toward_its_start() -> None:
    op = RandomWalkOperator(seed=1, step=0.05)
    op.connect()
    op.poll(0.0, _obs(np.zeros(3)))
    pushes = [op.poll(0.01 * k, _obs(np.array([1.0, 0.0, 0.0]))).twist[0] for k in range(1, 400)]
    assert np.mean(pushes[-100:]) < -0.5  # a tool 1 m to the right is steered back left


def test_a_short_soak_runs_with_recording_and_reports_rss(tmp_path) -> None:
    assert "soak" in BENCHMARKS.names()
    out = tmp_path / "soak.json"
    assert main(["--minutes", "0.05", "--actuators", "ideal", "--sample-s", "1", "--json", str(out)]) == 0
    results = json.loads(out.read_text())
    assert results["sim_minutes"] == pytest.approx(0.05)
    assert results["nonfinite_ticks"] == 0 and results["error_events"] == 0
    assert len(results["rss_samples_mb"]) == 4  # at 0, 1, 2 and 3 s
    assert results["recording_mb"] > 0 and results["deadman_presses"] >= 1


@pytest.mark.parametrize("argv", [["--minutes", "inf"], ["--minutes", "0"], ["--sample-s", "nan"]])
def test_nonsense_lengths_are_refused(argv: list[str], capsys) -> None:
    with pytest.raises(SystemExit) as err:
        main(argv)
    assert err.value.code == 2
    assert "must be a finite number > 0" in capsys.readouterr().err

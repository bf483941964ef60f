"""The comparison report from three recorded sessions: one table row each with the documented columns,
Markdown and HTML, and the plots."""

from __future__ import annotations

import json

import pytest

from app.core.config import InjectionConfig, SessionConfig
from app.core.errors import ConfigError
from app.operator.hooks import build_hooks
from app.session.loop import Session
from app.tools.report import COLUMNS, main

RUNS = {"seed_run": ("seed", 0.0), "pinv_run": ("pinv", 0.0), "delayed": ("seed", 150.0)}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("report")
    files = []
    for name, (resolver, delay_ms) in RUNS.items():
        cfg = SessionConfig(resolver=resolver, actuators="ideal", duration_s=3.0, record_path=tmp / f"{name}.rrd",
                            injection=InjectionConfig(delay_ms=delay_ms))
        with Session(cfg, hooks=build_hooks(cfg)) as session:
            metrics = session.run()
        (tmp / f"{name}_metrics.json").write_text(json.dumps(metrics))
        files += [tmp / f"{name}.rrd", tmp / f"{name}_metrics.json"]
    return tmp, files


def test_report_has_one_row_per_session_with_the_documented_columns(recorded, capsys) -> None:
    tmp, files = recorded
    out = tmp / "out"
    assert main([*map(str, files), "--out", str(out)]) == 0
    lines = (out / "report.md").read_text().splitlines()
    table = [line for line in lines if line.startswith("|")]
    assert table[0] == "| " + " | ".join(h for _, h in COLUMNS) + " |"
    rows = [line.strip("|").split(" | ") for line in table[2:]]
    assert [r[0].strip() for r in rows] == list(RUNS)
    assert [r[3] for r in rows] == ["seed", "pinv", "seed"]  # resolver column
    latency = [float(r[-1]) for r in rows]
    assert latency[0] < 1.0 and latency[2] == pytest.approx(150.0, abs=11.0)  # [ms]
    page = (out / "report.html").read_text()
    assert page.count("<tr>") == 4 and "input-to-valve latency [ms]" in page
    for name in ("completion_by_interface.png", "tracking_by_interface.png",
                 *(f"orientation_{n}.png" for n in RUNS)):
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000, name
        assert f"({name})" in "\n".join(lines) and f'src="{name}"' in page
    assert "seed_run" in capsys.readouterr().out


def test_report_from_recordings_alone_takes_names_from_the_command_log(recorded) -> None:
    from app.tools.report import load_sessions

    tmp, _ = recorded
    alone = tmp / "alone"
    alone.mkdir()
    for suffix in (".rrd", ".commands.jsonl"):
        (alone / f"pinv_run{suffix}").write_bytes((tmp / f"pinv_run{suffix}").read_bytes())
    (session,) = load_sessions([alone / "pinv_run.rrd"])
    assert session.row["resolver"] == "pinv" and session.row["tool_path_m"] > 0.1
    assert session.row["tracking_cosine"] > 0.99


def test_report_rejects_files_that_are_not_sessions(tmp_path) -> None:
    bad = tmp_path / "notes.json"
    bad.write_text("{}")
    with pytest.raises(ConfigError, match="not a session metrics file"):
        main([str(bad)])

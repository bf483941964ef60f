"""``repair`` mends killed recordings and never harms anything else."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from app.cli.main import main as cli_main
from app.core.errors import ConfigError, HmmError
from app.recording.repair import count_chunks, repair


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    """A real one-second session recording and its command log."""
    out = tmp_path_factory.mktemp("rec") / "s.rrd"
    assert cli_main(["--headless", "--world", "empty", "--driver", "scripted", "--actuators", "ideal",
                     "--duration", "1", "--record", str(out), "--no-progress"]) == 0
    assert out.with_suffix(".commands.jsonl").is_file()
    return out


@pytest.mark.parametrize("content", [b"", b"notes\n", os.urandom(4096), b"RRF2"])
def test_a_file_that_is_no_recording_is_refused_and_left_alone(tmp_path, content) -> None:
    path = tmp_path / "notes.txt"
    path.write_bytes(content)
    with pytest.raises(ConfigError, match=r"nothing was changed|not a Rerun recording|is empty"):
        repair(path)
    assert path.read_bytes() == content
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


def test_the_cli_says_so_in_one_line(tmp_path, capsys) -> None:
    path = tmp_path / "notes.txt"
    path.write_text("notes\n")
    assert cli_main(["repair", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "not a Rerun recording" in err
    assert path.read_text() == "notes\n"


def test_a_directory_is_named_as_a_directory(tmp_path) -> None:
    with pytest.raises(ConfigError, match="is a directory"):
        repair(tmp_path)


def test_a_recording_cut_inside_its_header_is_refused_unchanged(tmp_path, recording) -> None:
    cut = tmp_path / "cut.rrd"
    cut.write_bytes(recording.read_bytes()[:100])
    with pytest.raises(HmmError):
        repair(cut)
    assert cut.read_bytes() == recording.read_bytes()[:100]
    assert not (tmp_path / "cut.repairing.rrd").exists()


def test_repair_to_another_path_keeps_the_command_log_beside_it(tmp_path, recording) -> None:
    torn = tmp_path / "torn.rrd"
    data = recording.read_bytes()
    torn.write_bytes(data[: len(data) * 2 // 3])
    (tmp_path / "torn.commands.jsonl").write_bytes(recording.with_suffix(".commands.jsonl").read_bytes())
    out = repair(torn, tmp_path / "fixed.rrd")
    assert count_chunks(out) > 0
    assert (tmp_path / "fixed.commands.jsonl").read_bytes() == (tmp_path / "torn.commands.jsonl").read_bytes()
    assert torn.read_bytes() == data[: len(data) * 2 // 3]  # the source is never modified with -o
    with pytest.raises(ConfigError, match="exists"):
        repair(torn, out)  # never overwrites


def test_in_place_repair_replaces_the_file_only_when_whole(tmp_path, recording) -> None:
    torn = tmp_path / "torn.rrd"
    data = recording.read_bytes()
    torn.write_bytes(data[: len(data) // 2])
    repair(torn)
    assert count_chunks(torn) > 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["torn.rrd"]


@pytest.mark.parametrize("content", [b"", b"notes\n", os.urandom(2048)])
def test_report_names_a_file_that_is_no_recording(tmp_path, content, capsys) -> None:
    bad = tmp_path / "bad.rrd"
    bad.write_bytes(content)
    assert cli_main(["report", str(bad), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and str(bad) in err


def test_report_on_a_torn_recording_suggests_repair_or_reads_what_is_whole(tmp_path, recording, capsys) -> None:
    torn = tmp_path / "torn.rrd"
    data = recording.read_bytes()
    torn.write_bytes(data[: len(data) // 2])
    code = cli_main(["report", str(torn), "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err.strip()
    assert code == 0 or ("repair" in err and err.count("\n") == 0)


def test_report_refuses_an_out_path_that_is_a_file(tmp_path, recording, capsys) -> None:
    out = tmp_path / "out.md"
    out.write_text("keep\n")
    assert cli_main(["report", str(recording), "--out", str(out)]) == 2
    assert out.read_text() == "keep\n"

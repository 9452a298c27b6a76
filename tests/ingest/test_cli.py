"""``axlebox ingest``: exit codes, the one-line errors, results checked through the library."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from axlebox.cli import cli
from axlebox.ingest import read_ride_table

from .test_bad_inputs import flip_in_chunk, truncate


@pytest.fixture
def runner() -> CliRunner:
    return CliRunner()


def test_ingest_writes_ride_tables(
    runner: CliRunner, tmp_path: Path, ros2_ride: Path, small_ride: Path
) -> None:
    out = tmp_path / "out"
    res = runner.invoke(cli, ["ingest", str(ros2_ride), str(small_ride), "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert f"{ros2_ride} -> {out / 'ride_ros2.parquet'}: 300 rows, 49 signals" in res.stdout
    table = read_ride_table(out / "ride_ros2.parquet")
    assert len(table.signals) == 49 and table.rate_hz == 150.0
    assert (out / "small.parquet").exists()


def test_ingest_json_summary_and_options(
    runner: CliRunner, tmp_path: Path, ros2_ride: Path
) -> None:
    res = runner.invoke(
        cli,
        [
            "ingest",
            str(ros2_ride),
            "--out",
            str(tmp_path),
            "--json",
            "--rate",
            "100",
            "--time-source",
            "log_time",
            "--max-gap",
            "0.1",
            "--require",
            "/vehicle/speed",
        ],
    )
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout)
    (ride,) = summary["rides"]
    assert ride["signals"] == 49 and ride["problems"] == [] and ride["unmapped_topics"] == []
    table = read_ride_table(ride["output"])
    assert table.rate_hz == 100.0 and table.meta["time_source"] == "log_time"


def _one_error_line(stderr: str, path: Path, text: str) -> None:
    lines = [ln for ln in stderr.splitlines() if ln.startswith("axlebox: error:")]
    assert len(lines) == 1, stderr
    assert lines[0].startswith(f"axlebox: error: {path}: ") and text in lines[0]
    assert "Traceback" not in stderr


@pytest.mark.parametrize(
    ("content", "options", "text"),
    [
        (b"", [], "file is empty (0 bytes)"),
        (b"hello world, not mcap", [], "not an MCAP file"),
        ("truncate", ["--strict"], "truncated at byte"),
        ("flip", [], "CRC mismatch in chunk"),
        ("same", ["--require", "/vehicle/odometer"], "required topic '/vehicle/odometer'"),
    ],
)
def test_bad_inputs_one_line_exit_1_no_output(
    runner: CliRunner,
    tmp_path: Path,
    small_ride: Path,
    content: bytes | str,
    options: list[str],
    text: str,
) -> None:
    good = small_ride.read_bytes()
    data = (
        {"truncate": truncate(good), "flip": flip_in_chunk(good), "same": good}.get(
            content, content
        )
        if isinstance(content, str)
        else content
    )
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(data)
    out = tmp_path / "out"
    res = runner.invoke(cli, ["ingest", str(bad), "--out", str(out), *options])
    assert res.exit_code == 1
    _one_error_line(res.stderr, bad, text)
    assert not out.exists() or list(out.iterdir()) == []


def test_truncated_default_salvages_with_a_warning(
    runner: CliRunner, tmp_path: Path, small_ride: Path
) -> None:
    bad = tmp_path / "cut.mcap"
    bad.write_bytes(truncate(small_ride.read_bytes()))
    res = runner.invoke(cli, ["ingest", str(bad), "--out", str(tmp_path / "out")])
    assert res.exit_code == 0, res.output
    assert "axlebox: warning:" in res.stderr and "truncated at byte" in res.stderr
    table = read_ride_table(tmp_path / "out" / "cut.parquet")
    assert table.report["truncated"] and table.report["problems"][0]["kind"] == "TruncatedFileError"


def test_lenient_records_a_crc_mismatch(
    runner: CliRunner, tmp_path: Path, small_ride: Path
) -> None:
    bad = tmp_path / "flip.mcap"
    bad.write_bytes(flip_in_chunk(small_ride.read_bytes()))
    res = runner.invoke(cli, ["ingest", str(bad), "--out", str(tmp_path / "o"), "--lenient"])
    assert res.exit_code == 0, res.output
    table = read_ride_table(tmp_path / "o" / "flip.parquet")
    assert table.report["chunks_skipped"] == 1


def test_strict_and_lenient_together_is_a_usage_error(
    runner: CliRunner, tmp_path: Path, small_ride: Path
) -> None:
    res = runner.invoke(
        cli, ["ingest", str(small_ride), "--out", str(tmp_path), "--strict", "--lenient"]
    )
    assert res.exit_code == 2 and "--strict and --lenient exclude each other" in res.stderr


def test_bad_mapping_file(runner: CliRunner, tmp_path: Path, small_ride: Path) -> None:
    res = runner.invoke(
        cli,
        [
            "ingest",
            str(small_ride),
            "--out",
            str(tmp_path / "o"),
            "--map",
            str(tmp_path / "nope.toml"),
        ],
    )
    assert res.exit_code == 1
    assert res.stderr.strip() == f"axlebox: error: {tmp_path / 'nope.toml'}: mapping file not found"


def test_debug_shows_the_traceback(runner: CliRunner, tmp_path: Path) -> None:
    bad = tmp_path / "e.mcap"
    bad.write_bytes(b"")
    res = runner.invoke(cli, ["--debug", "ingest", str(bad), "--out", str(tmp_path)])
    assert res.exit_code == 1 and res.exception is not None


def test_help(runner: CliRunner) -> None:
    res = runner.invoke(cli, ["ingest", "--help"])
    assert res.exit_code == 0
    for opt in ("--out", "--map", "--rate", "--time-source", "--strict", "--lenient", "--json"):
        assert opt in res.stdout


def test_two_inputs_with_one_output_name(
    runner: CliRunner, tmp_path: Path, small_ride: Path
) -> None:
    other = tmp_path / "b" / small_ride.name
    other.parent.mkdir()
    other.write_bytes(small_ride.read_bytes())
    res = runner.invoke(cli, ["ingest", str(small_ride), str(other), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "would both write" in res.stderr


def test_quiet_and_verbose(runner: CliRunner, tmp_path: Path, small_ride: Path) -> None:
    bad = tmp_path / "cut.mcap"
    bad.write_bytes(truncate(small_ride.read_bytes()))
    res = runner.invoke(cli, ["ingest", str(bad), "--out", str(tmp_path / "q"), "--quiet"])
    assert res.exit_code == 0 and res.stdout == "" and res.stderr == ""  # no warning either
    assert read_ride_table(tmp_path / "q" / "cut.parquet").report["truncated"]
    res = runner.invoke(cli, ["ingest", str(small_ride), "--out", str(tmp_path / "v"), "-v"])
    assert res.exit_code == 0, res.output
    size = small_ride.stat().st_size
    assert f"{small_ride}: {size / 1e6:.1f} MB in " in res.stderr and " MB/s), " in res.stderr
    assert "ingesting 1/1 small.mcap" in res.stderr
    res = runner.invoke(cli, ["ingest", str(bad), "--out", str(tmp_path / "e"), "-q", "--strict"])
    assert res.exit_code == 1 and res.stderr.startswith(f"axlebox: error: {bad}: ")


def test_ingest_options_on_ride_tables_warn(
    runner: CliRunner, tmp_path: Path, small_ride: Path
) -> None:
    runner.invoke(cli, ["ingest", str(small_ride), "--out", str(tmp_path / "t")])
    table = tmp_path / "t" / "small.parquet"
    res = runner.invoke(cli, ["viz", str(table), "--out", str(tmp_path / "r"), "--rate", "100"])
    assert res.stderr.startswith(
        f"axlebox: warning: the ingest options apply to MCAP logs only; {table} are ride "
        "tables, read as they were ingested\n"
    )

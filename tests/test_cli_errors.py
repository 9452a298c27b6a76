"""Every verb fails in one line: library errors, bugs and library changes, bad numbers."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from axlebox.cli import cli

INTERNAL = "(rerun with --debug for the traceback)"


def _boom(*args: object, **kwargs: object) -> None:
    raise TypeError("__init__() got an unexpected keyword argument 'expanded'")


@pytest.mark.parametrize(
    ("target", "args"),
    [
        ("axlebox.sim.simulate_fleet", ["simulate", "--out", "{tmp}/sim"]),
        ("axlebox.ingest.ingest_file", ["ingest", "{tmp}/a.mcap", "--out", "{tmp}/t"]),
        ("axlebox.demo.run_full_demo", ["demo", "--out", "{tmp}/demo"]),
        ("axlebox.viz.write_recordings", ["viz", "{tmp}/a.parquet", "--out", "{tmp}/rrd"]),
    ],
)
def test_unexpected_exception_is_one_line(
    target: str, args: list[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    module, _, name = target.rpartition(".")
    monkeypatch.setattr(f"{module}.{name}", _boom)
    argv = [a.format(tmp=tmp_path) for a in args]
    res = CliRunner().invoke(cli, argv)
    assert res.exit_code == 1, res.output
    assert res.stderr == (
        "axlebox: internal error: TypeError: __init__() got an unexpected keyword argument "
        f"'expanded' {INTERNAL}\n"
    )
    assert "Traceback" not in res.output
    debug = CliRunner().invoke(cli, ["--debug", *argv])
    assert isinstance(debug.exception, TypeError)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["simulate", "--out", "x", "--jitter-ms", "nan"], "'nan' is not a finite number"),
        (["simulate", "--out", "x", "--duration", "inf"], "is not in the range"),
        (["simulate", "--out", "x", "--speed-kmh", "nan"], "expected values from 1 to 200"),
        (["simulate", "--out", "x", "--speed-kmh", "30..1e6"], "expected values from 1 to 200"),
        (["ingest", "a.mcap", "--out", "x", "--rate", "1e9"], "1.0<=x<=10000.0"),
        (["ingest", "a.mcap", "--out", "x", "--max-gap", "-1"], "0.0<=x<=3600.0"),
        (["export", "a.parquet", "--out", "x", "--segment-m", "nan"], "not a finite number"),
    ],
)
def test_numbers_are_range_checked_before_any_work(
    args: list[str], message: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(cli, args)
    assert res.exit_code == 2
    assert message in res.stderr
    assert not (tmp_path / "x").exists()


def test_console_script_prints_no_traceback(tmp_path: Path) -> None:
    """The installed entry point, in its own process: a usage error and a library error."""
    run = [sys.executable, "-c", "from axlebox.cli import main; main()"]
    res = subprocess.run(
        [*run, "simulate", "--out", str(tmp_path), "--jitter-ms", "nan"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert res.returncode == 2 and "Traceback" not in res.stderr
    res = subprocess.run(
        [*run, "ingest", str(tmp_path / "missing.mcap"), "--out", str(tmp_path / "t")],
        capture_output=True,
        text=True,
        check=False,
    )
    assert res.returncode == 1
    assert res.stderr.startswith("axlebox: error: ") and res.stderr.count("\n") == 1


def test_the_fit_choices_are_the_librarys() -> None:
    from axlebox import cli as cli_module
    from axlebox.process.fit import FitOptions
    from axlebox.process.fit_siso import STRUCTURES
    from axlebox.process.invert import METHODS as INVERT_METHODS
    from axlebox.process.methods import METHODS

    assert tuple(METHODS) == cli_module.FIT_METHODS
    assert FitOptions().methods == cli_module.DEFAULT_FIT_METHODS
    assert cli_module.SISO_STRUCTURES == STRUCTURES
    assert tuple(sorted(INVERT_METHODS)) == cli_module.INVERT_METHODS


def test_python_dash_m_axlebox(tmp_path: Path) -> None:
    """``python -m axlebox`` is the same command line, exit codes and one-line errors too."""
    run = [sys.executable, "-m", "axlebox"]
    res = subprocess.run([*run, "--help"], capture_output=True, text=True, check=False)
    assert res.returncode == 0 and "Usage: axlebox [OPTIONS] COMMAND" in res.stdout
    for verb in ("simulate", "ingest", "fit", "reconstruct", "export", "viz", "batch", "demo"):
        assert f"  {verb}" in res.stdout
    res = subprocess.run(
        [*run, "ingest", str(tmp_path / "missing.mcap"), "--out", str(tmp_path / "t")],
        capture_output=True,
        text=True,
        check=False,
    )
    assert res.returncode == 1
    assert res.stderr == f"axlebox: error: {tmp_path / 'missing.mcap'}: file not found\n"


@pytest.mark.parametrize(
    "verb", ["simulate", "ingest", "fit", "reconstruct", "export", "viz", "batch", "demo"]
)
def test_every_verb_has_quiet_and_verbose(verb: str) -> None:
    res = CliRunner().invoke(cli, [verb, "--help"])
    assert res.exit_code == 0
    assert "-q, --quiet" in res.stdout and "-v, --verbose" in res.stdout


@pytest.mark.parametrize("verb", ["ingest", "fit", "reconstruct", "export", "viz", "batch"])
def test_every_verb_reading_mcap_has_the_ingest_options(verb: str) -> None:
    res = CliRunner().invoke(cli, [verb, "--help"])
    for opt in ("--map", "--rate", "--time-source", "--max-gap", "--require", "--strict"):
        assert opt in res.stdout, opt
    assert "--lenient" in res.stdout

"""No verb writes over one of its inputs (one check, axlebox.paths.check_not_inputs;
reconstruct's own refusal is tested in tests/process/test_robustness.py)."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from axlebox.cli import cli

CASES = {
    "fit": (
        ["a.parquet", "b.parquet"],
        ["fit", "a.parquet", "b.parquet", "--out", "a.parquet", "--input", "ws1_left.force.z"],
        "a.parquet",
    ),
    "ingest": (["d/a.parquet"], ["ingest", "d/a.parquet", "--out", "d"], "d/a.parquet"),
    "viz": (["d/a.rrd"], ["viz", "d/a.rrd", "--out", "d"], "d/a.rrd"),
}


@pytest.mark.parametrize("verb", sorted(CASES))
def test_no_verb_writes_over_its_input(
    verb: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    files, argv, victim = CASES[verb]
    monkeypatch.chdir(tmp_path)
    (tmp_path / "d").mkdir()
    for f in files:
        (tmp_path / f).write_bytes(b"precious " + f.encode())
    res = CliRunner().invoke(cli, argv)
    assert res.exit_code == 1, res.output
    assert res.stderr == (
        f"axlebox: error: {victim}: would write over the input {victim}; choose another output\n"
    )
    for f in files:
        assert (tmp_path / f).read_bytes() == b"precious " + f.encode()


def test_export_does_not_write_over_its_input(tmp_path: Path) -> None:
    from axlebox.ingest import write_ride_table
    from tests.export.conftest import make_ride, random_profile

    # a ride table where its own export would go
    target = tmp_path / "ds/samples/vehicle=veh-1/date=2026-01-01/veh-1-r000.parquet"
    target.parent.mkdir(parents=True)
    write_ride_table(make_ride(random_profile(0), duration_s=5.0), target)
    before = target.read_bytes()
    res = CliRunner().invoke(cli, ["export", str(target), "--out", str(tmp_path / "ds")])
    assert res.exit_code == 1, res.output
    assert res.stderr == (
        f"axlebox: error: {target}: would write over the input {target}; choose another output\n"
    )
    assert target.read_bytes() == before
    assert [p for p in (tmp_path / "ds").rglob("*") if p.is_file()] == [target]

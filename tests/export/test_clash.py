"""Two different rides under one vehicle and ride id: refused, replaced or renamed — never a
silent overwrite; the same ride exported again is a replace."""

from __future__ import annotations

import dataclasses
import types
from pathlib import Path

import pandas as pd
import pytest
from click.testing import CliRunner

from axlebox.cli import cli
from axlebox.errors import ClashError, InputError
from axlebox.export import export_ride, export_rides
from axlebox.ingest import write_ride_table
from tests.export.conftest import make_ride, random_profile

DAY = 86_400 * 10**9
SHA_A, SHA_B = "a" * 64, "b" * 64


def ride(sha: str | None, *, seed: int = 0, name: str = "log.mcap", **kw):
    """A ride of id veh-1-r000 read from a log with this SHA-256 (None: not recorded)."""
    table = make_ride(random_profile(seed), duration_s=10.0, **kw)
    source = {"name": name} if sha is None else {"name": name, "sha256": sha}
    return dataclasses.replace(table, meta=types.MappingProxyType({**table.meta, "source": source}))


def files(root: Path) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*.parquet"))}


def rides(root: Path) -> pd.DataFrame:
    return pd.read_parquet(root / "rides").sort_values("ride_id").reset_index(drop=True)


def test_another_ride_under_a_taken_id_is_refused_and_nothing_changes(tmp_path):
    export_ride(ride(SHA_A, name="day1.mcap"), tmp_path)
    before = files(tmp_path)
    with pytest.raises(ClashError) as err:
        export_ride(ride(SHA_B, seed=1, name="day2.mcap"), tmp_path)
    assert str(err.value) == (
        f"day2.mcap: ride id veh-1-r000 of vehicle veh-1 is already in {tmp_path} from "
        "day1.mcap (sha256 aaaaaaaaaaaa), other content; nothing written (export "
        "--on-conflict rename keeps both, replace overwrites)"
    )
    assert files(tmp_path) == before


def test_the_same_ride_again_is_a_replace(tmp_path):
    export_ride(ride(SHA_A, seed=0), tmp_path)
    export_ride(ride(SHA_A, seed=3), tmp_path)  # re-ingested, reconstructed anew: same log
    got = rides(tmp_path)
    assert got.ride_id.tolist() == ["veh-1-r000"] and got.source_sha256.tolist() == [SHA_A]


def test_replace_overwrites_the_other_ride(tmp_path):
    export_ride(ride(SHA_A), tmp_path)
    export_ride(ride(SHA_B, seed=1), tmp_path, on_conflict="replace")
    assert rides(tmp_path).source_sha256.tolist() == [SHA_B]


def test_rename_keeps_both_and_is_stable(tmp_path):
    export_ride(ride(SHA_A), tmp_path)
    written = export_ride(ride(SHA_B, seed=1), tmp_path, on_conflict="rename")
    assert [p.name for p in written] == ["veh-1-r000-bbbbbbbb.parquet"] * 3
    got = rides(tmp_path)
    assert got.ride_id.tolist() == ["veh-1-r000", "veh-1-r000-bbbbbbbb"]
    assert got.source_sha256.tolist() == [SHA_A, SHA_B]
    seg = pd.read_parquet(tmp_path / "samples")
    assert set(seg.ride_id) == {"veh-1-r000", "veh-1-r000-bbbbbbbb"}
    before = files(tmp_path)
    again = export_ride(ride(SHA_B, seed=1), tmp_path, on_conflict="rename")
    assert again == written and files(tmp_path) == before  # the same name, the same bytes
    export_ride(ride(SHA_A), tmp_path, on_conflict="rename")  # the first keeps its own id
    assert files(tmp_path) == before
    # a third ride under the id: the next free name
    third = export_ride(ride("b" * 8 + "c" * 56, seed=2), tmp_path, on_conflict="rename")
    assert third[0].name == f"veh-1-r000-{'b' * 8}{'c' * 8}.parquet"


def test_the_same_id_on_another_date_is_the_same_key(tmp_path):
    """The datasets keep one file per vehicle and ride id, whatever the date."""
    export_ride(ride(SHA_A), tmp_path)
    later = ride(SHA_B, seed=1)
    later = dataclasses.replace(later, time=later.time + DAY)
    with pytest.raises(ClashError, match=r"is already in .* from log\.mcap"):
        export_ride(later, tmp_path)
    assert {p.parent.name for p in tmp_path.rglob("*.parquet")} == {"date=2026-01-01"}


def test_rides_without_a_recorded_source_cannot_be_told_apart(tmp_path):
    export_ride(ride(None), tmp_path)
    with pytest.raises(ClashError, match=r"veh-1-r000 of vehicle veh-1 is already in .* from log"):
        export_ride(ride(None, seed=1), tmp_path)
    with pytest.raises(ClashError, match="records no source SHA-256 to be renamed by"):
        export_ride(ride(None, seed=1), tmp_path, on_conflict="rename")
    export_ride(ride(None, seed=1), tmp_path, on_conflict="replace")


def test_a_clash_within_one_export_writes_nothing(tmp_path):
    tables = [ride(SHA_A, name="a.mcap"), ride(SHA_B, seed=1, name="b.mcap")]
    with pytest.raises(ClashError, match=r"^b.mcap: ride id veh-1-r000 .* from a.mcap"):
        export_rides(tables, tmp_path)
    assert not list(tmp_path.rglob("*.parquet"))
    export_rides(tables, tmp_path, on_conflict="rename")
    assert rides(tmp_path).ride_id.tolist() == ["veh-1-r000", "veh-1-r000-bbbbbbbb"]


def test_an_unknown_on_conflict_is_refused(tmp_path):
    with pytest.raises(InputError, match="on_conflict must be one of error, replace, rename"):
        export_ride(ride(SHA_A), tmp_path, on_conflict="merge")
    assert not tmp_path.exists() or not list(tmp_path.rglob("*.parquet"))


# --- the command line -------------------------------------------------------------------


@pytest.fixture
def two_logs(tmp_path):
    """Two ride tables of different logs that share vehicle and ride id."""
    for d in ("day1", "day2"):
        (tmp_path / d).mkdir()
    a = write_ride_table(ride(SHA_A, name="day1.mcap"), tmp_path / "day1" / "veh-1-r000.parquet")
    b = write_ride_table(
        ride(SHA_B, seed=1, name="day2.mcap"), tmp_path / "day2" / "veh-1-r000.parquet"
    )
    return a, b


def test_cli_refuses_a_clash_naming_both_sources(two_logs, tmp_path):
    a, b = two_logs
    out = tmp_path / "ds"
    res = CliRunner().invoke(cli, ["export", str(a), str(b), "--out", str(out)])
    assert res.exit_code == 1
    assert res.stderr.strip().splitlines() == [
        f"axlebox: error: {b}: ride id veh-1-r000 of vehicle veh-1 is already in {out} from "
        f"{a} (sha256 aaaaaaaaaaaa), other content; nothing written (export --on-conflict "
        "rename keeps both, replace overwrites)"
    ]
    assert not out.exists() or not list(out.rglob("*.parquet"))
    # and against a dataset that holds the first already
    assert CliRunner().invoke(cli, ["export", str(a), "--out", str(out)]).exit_code == 0
    res = CliRunner().invoke(cli, ["export", str(b), "--out", str(out)])
    assert res.exit_code == 1
    assert res.stderr.strip() == (
        f"axlebox: error: {b}: ride id veh-1-r000 of vehicle veh-1 is already in {out} from "
        "day1.mcap (sha256 aaaaaaaaaaaa), other content; nothing written (export --on-conflict "
        "rename keeps both, replace overwrites)"
    )
    assert rides(out).source_sha256.tolist() == [SHA_A]


def test_cli_rename_and_replace(two_logs, tmp_path):
    a, b = two_logs
    out = tmp_path / "ds"
    args = ["export", str(a), str(b), "--out", str(out), "--on-conflict", "rename"]
    res = CliRunner().invoke(cli, args)
    assert res.exit_code == 0, res.output
    assert (
        f"axlebox: warning: {b}: ride id veh-1-r000 is taken by another ride; exported as "
        "veh-1-r000-bbbbbbbb"
    ) in res.stderr.splitlines()
    assert f"{b} -> veh-1-r000-bbbbbbbb: 1500 samples" in res.stdout.splitlines()
    assert rides(out).source_sha256.tolist() == [SHA_A, SHA_B]
    again = CliRunner().invoke(cli, [*args, "--json"])  # stable: nothing new
    assert again.exit_code == 0
    assert '"renamed_from": "veh-1-r000"' in again.stdout
    assert len(rides(out)) == 2
    res = CliRunner().invoke(cli, ["export", str(b), "--out", str(out), "--on-conflict", "replace"])
    assert res.exit_code == 0
    assert rides(out).source_sha256.tolist() == [SHA_B, SHA_B]  # r000 now holds b

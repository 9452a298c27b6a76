"""The full demo on a tiny fleet: every stage's output is there and readable by its consumer."""

import duckdb
import pytest
from click.testing import CliRunner

from axlebox.cli import cli
from axlebox.demo import run_full_demo
from tests.fast_fit import FAST


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    return run_full_demo(
        tmp_path_factory.mktemp("full"),
        seed=4,
        train_rides=4,
        train_duration_s=10.0,
        test_rides=1,
        test_duration_s=20.0,
        options=FAST,
    )


def test_every_stage_wrote_its_output(demo):
    out = demo.dataset.parent
    assert len(list((out / "rides").glob("*.mcap"))) == 5
    assert len(list((out / "tables").glob("*.parquet"))) == 5
    assert len(list((out / "recon").glob("*.parquet"))) == 5
    test_ride = demo.process.rides[-1]  # the one test ride: fals-01-<tag>-r004
    assert test_ride.name.startswith("fals-01-") and test_ride.name.endswith("-r004.mcap")
    assert [p.name for p in demo.recordings] == [f"{test_ride.stem}.rrd"]
    assert demo.recordings[0].stat().st_size > 10_000
    for name in ("samples", "rides", "segments", "passes", "alignments"):
        assert any((demo.dataset / name).rglob("*.parquet")), name


def test_the_dataset_answers_an_analysts_query(demo):
    con = duckdb.connect()
    rides = con.execute(
        f"SELECT count(*) AS n, count(DISTINCT route_id) AS routes FROM read_parquet("
        f"'{demo.dataset}/rides/**/*.parquet', hive_partitioning = true)"
    ).fetchone()
    assert rides == (5, 2)
    worst = con.execute(
        f"SELECT max(std_m) FROM read_parquet('{demo.dataset}/segments/**/*.parquet', "
        f"hive_partitioning = true) WHERE band = 'D1' AND observable"
    ).fetchone()[0]
    assert 2e-4 < worst < 1e-2  # a D1 standard deviation of a few tenths of a mm to some mm


def test_demo_verb_help():
    res = CliRunner().invoke(cli, ["demo", "--help"])
    assert res.exit_code == 0
    assert "--out" in res.stdout

"""A simulated fleet through simulate → ingest → fit → reconstruct → export: the README query."""

from __future__ import annotations

import dataclasses
import types

import duckdb
import numpy as np
import pandas as pd
import polars as pl
import pytest

from axlebox.export import export_rides, ride_segments
from axlebox.process.reconstruct import score_ride

ERRORS = {1: 7.3, 2: -12.1, 5: 20.0}  # start-position errors of rides r001, r002, r005, m


def with_start_error(table, error_m):
    ride = dict(table.meta["ride"])
    ride["track_start_m"] = repr(float(ride["track_start_m"]) + error_m)
    return dataclasses.replace(table, meta=types.MappingProxyType({**table.meta, "ride": ride}))


@pytest.fixture(scope="module")
def exported(fleet, tmp_path_factory):
    root = tmp_path_factory.mktemp("fleet-dataset")
    tables = [with_start_error(t, ERRORS.get(int(t.ride_id[-3:]), 0.0)) for t in fleet.recon]
    export_rides(tables, root)
    return root


def test_worst_d1_segments_last_night(exported):
    root = exported.as_posix()
    worst = duckdb.sql(
        f"""
        SELECT vehicle, ride_id, rail, start_m, end_m, std_m, mean_to_peak_m, speed_mps
        FROM read_parquet('{root}/segments/**/*.parquet', hive_partitioning = true)
        WHERE band = 'D1' AND observable AND std_m IS NOT NULL
          AND date = DATE '2026-01-01'
        ORDER BY std_m DESC
        LIMIT 10
        """
    ).df()
    usable = duckdb.sql(
        f"SELECT count(*) FROM read_parquet('{root}/segments/**/*.parquet') "
        "WHERE band = 'D1' AND std_m IS NOT NULL"
    ).fetchall()[0][0]
    assert len(worst) == min(10, usable) >= 8  # 12-30 s rides: few whole 200 m segments
    assert worst.std_m.is_monotonic_decreasing
    assert (worst.std_m > 0.5e-3).all() and (worst.std_m < 5e-3).all()  # ore-high: mm level
    assert set(worst.vehicle) == {"fals-01"}


def test_polars_answers_the_same_question(exported):
    top = (
        pl.scan_parquet(f"{exported.as_posix()}/segments/**/*.parquet", hive_partitioning=True)
        .filter((pl.col("band") == "D1") & pl.col("observable") & pl.col("std_m").is_not_null())
        .sort("std_m", descending=True)
        .head(10)
        .collect()
    )
    duck = duckdb.sql(
        f"SELECT std_m FROM read_parquet('{exported.as_posix()}/segments/**/*.parquet') "
        "WHERE band = 'D1' AND observable AND std_m IS NOT NULL ORDER BY std_m DESC LIMIT 10"
    ).fetchall()
    np.testing.assert_array_equal(top["std_m"].to_numpy(), [r[0] for r in duck])


def test_reconstructed_segment_statistics_match_the_true_profile(fleet):
    test_ride = fleet.ride(6)
    truth = dict(test_ride.signals)
    valid = dict(test_ride.valid)
    for side in ("left", "right"):
        truth[f"recon.ws1_{side}.irr.z"] = test_ride.signals[f"truth.ws1_{side}.irr.z"]
        valid[f"recon.ws1_{side}.irr.z"] = test_ride.valid[f"truth.ws1_{side}.irr.z"]
    true_table = dataclasses.replace(
        test_ride, signals=types.MappingProxyType(truth), valid=types.MappingProxyType(valid)
    )
    rec = ride_segments(test_ride, segment_m=100.0).to_pandas()
    tru = ride_segments(true_table, segment_m=100.0).to_pandas()
    d1 = rec.band == "D1"
    both = rec[d1].std_m.notna()
    assert both.sum() >= 2
    np.testing.assert_allclose(rec[d1][both].std_m, tru[d1][both].std_m, rtol=0.15)
    assert rec[rec.band == "D3"].std_m.isna().all()  # 12.5 m/s: D3 not observable


def test_rides_dataset_holds_scores_and_quality(fleet, exported):
    rides = pd.read_parquet(exported / "rides").set_index("ride_id")
    assert len(rides) == 7 and rides.reconstructed.all()
    r = rides.loc[fleet.ride_id(6)]
    t = fleet.ride(6)
    expected = {s.target: s.pearson for s in score_ride(t)}
    assert {s["target"]: s["pearson"] for s in r.scores} == expected
    assert r.route_id == fleet.route_id(6) != fleet.route_id(0)  # the test ride's other line
    assert r.route_id.startswith("line-") and r.source_sha256 == t.meta["source"]["sha256"]
    assert r.coverage_d1 == pytest.approx(1.0) and r.coverage_d3 == pytest.approx(0.0)


def test_passes_of_the_simulated_route_are_aligned(fleet, exported):
    line = fleet.route_id(0)
    assert {fleet.route_id(k) for k in range(6)} == {line}
    al = pd.read_parquet(exported / f"alignments/route={line}").set_index("ride_id")
    assert al.aligned.all() and len(al) == 6
    for k, err in ERRORS.items():
        assert al.loc[fleet.ride_id(k), "offset_m"] == pytest.approx(-err, abs=0.25)
    rest = al.drop(index=[fleet.ride_id(k) for k in ERRORS])
    assert (rest.offset_m.abs() < 0.25).all()
    passes = pd.read_parquet(exported / f"passes/route={line}/passes.parquet")
    assert passes[passes.band == "D1"].passes.max() >= 3

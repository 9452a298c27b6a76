"""The datasets on disk: partitions, replace-by-ride, safe names, and what DuckDB, Polars and
pandas read back compared with pyarrow."""

from __future__ import annotations

import dataclasses
import json
import types
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import duckdb
import numpy as np
import pandas as pd
import polars as pl
import pyarrow as pa
import pyarrow.dataset as ds
import pyarrow.parquet as pq
import pytest

from axlebox import __version__
from axlebox.errors import InputError
from axlebox.export import (
    RIDES_COLUMNS,
    SAMPLES_HEAD,
    SCHEMA_VERSION,
    SEGMENTS_COLUMNS,
    export_ride,
    safe_name,
)
from axlebox.ingest import RideTable

from .conftest import T0, make_ride, random_profile

DAY = 86_400 * 1_000_000_000
HIVE = ds.partitioning(pa.schema([("vehicle", pa.string()), ("date", pa.string())]), flavor="hive")


def rides() -> list[RideTable]:
    z = random_profile(5)
    return [
        make_ride(z, ride_id="veh-1-r000", vehicle="veh-1", true_start_m=0.0, duration_s=40.0),
        make_ride(
            z,
            ride_id="veh-1-r001",
            vehicle="veh-1",
            true_start_m=100.0,
            start_ns=T0 + DAY,
            duration_s=30.0,
        ),
        make_ride(
            z,
            ride_id="veh-2-r000",
            vehicle="veh-2",
            true_start_m=50.0,
            speed_mps=30.0,
            duration_s=30.0,
            coverage={"D1": 1.0, "D2": 0.6, "D3": 0.0},
        ),
    ]


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("dataset")
    for t in rides():
        export_ride(t, root)
    return root


def test_layout_is_hive_partitioned_one_file_per_ride(dataset):
    files = sorted(p.relative_to(dataset).as_posix() for p in dataset.rglob("*.parquet"))
    expected = [
        f"{d}/vehicle={v}/date={day}/{r}.parquet"
        for d in ("rides", "samples", "segments")
        for v, day, r in [
            ("veh-1", "2026-01-01", "veh-1-r000"),
            ("veh-1", "2026-01-02", "veh-1-r001"),
            ("veh-2", "2026-01-01", "veh-2-r000"),
        ]
    ]
    assert files == sorted(expected)
    assert not [p for p in dataset.rglob("*") if p.name.startswith(".")]  # no temp files left


def test_files_carry_schema_metadata_units_and_zstd(dataset):
    f = dataset / "segments/vehicle=veh-1/date=2026-01-01/veh-1-r000.parquet"
    meta = json.loads(pq.read_schema(f).metadata[b"axlebox"])
    assert meta["schema"] == "axlebox.export.segments"
    assert meta["schema_version"] == SCHEMA_VERSION
    assert meta["software_version"] == __version__
    assert meta["units"]["std_m"] == "m" and meta["segment_m"] == 200.0
    assert pq.ParquetFile(f).metadata.row_group(0).column(0).compression == "ZSTD"
    s = pq.read_schema(dataset / "samples/vehicle=veh-1/date=2026-01-01/veh-1-r000.parquet")
    assert s.names[:4] == [c.name for c in SAMPLES_HEAD]
    assert s.names[4:] == sorted(s.names[4:])
    assert s.field("recon.ws1_left.irr.z").metadata[b"unit"] == b"m"
    assert s.field("time").type == pa.timestamp("ns", "UTC")


def test_stable_column_order(dataset):
    for name, cols in (("rides", RIDES_COLUMNS), ("segments", SEGMENTS_COLUMNS)):
        for f in (dataset / name).rglob("*.parquet"):
            assert pq.read_schema(f).names == [c.name for c in cols]


def test_duckdb_reads_with_hive_partitions_and_filters_like_pyarrow(dataset):
    glob = (dataset / "segments" / "**" / "*.parquet").as_posix()
    sql = f"""
        SELECT ride_id, signal, band, segment_index, std_m, mean_to_peak_m, observable, vehicle,
               CAST(date AS VARCHAR) AS date
        FROM read_parquet('{glob}', hive_partitioning = true)
        WHERE vehicle = 'veh-1' AND date = DATE '2026-01-01'
        ORDER BY signal, band, segment_index
    """
    got = duckdb.sql(sql).df()
    ref = (
        ds.dataset(dataset / "segments", format="parquet", partitioning=HIVE)
        .to_table(filter=(ds.field("vehicle") == "veh-1") & (ds.field("date") == "2026-01-01"))
        .to_pandas()
        .sort_values(["signal", "band", "segment_index"])
        .reset_index(drop=True)
    )
    assert len(got) == len(ref) > 0
    assert set(got.ride_id) == {"veh-1-r000"} and set(got.date) == {"2026-01-01"}
    for col in ("segment_index", "std_m", "mean_to_peak_m", "observable"):
        np.testing.assert_array_equal(got[col].to_numpy(), ref[col].to_numpy())
    # aggregates over every partition agree too
    agg = duckdb.sql(
        f"SELECT vehicle, count(*) AS n, sum(std_m) AS s FROM read_parquet('{glob}', "
        "hive_partitioning = true) GROUP BY vehicle ORDER BY vehicle"
    ).fetchall()
    whole = ds.dataset(dataset / "segments", format="parquet", partitioning=HIVE).to_table()
    for vehicle, n, s in agg:
        part = whole.filter(pa.compute.equal(whole["vehicle"], vehicle))
        assert n == part.num_rows
        assert s == pytest.approx(pa.compute.sum(part["std_m"]).as_py(), rel=1e-12)


def test_duckdb_reads_samples_and_joins_rides(dataset):
    root = dataset.as_posix()
    rows = duckdb.sql(
        f"""
        SELECT r.ride_id, count(*) AS n, max(s."recon.ws1_left.irr.z") AS peak,
               any_value(r.speed_mean_mps) AS v
        FROM read_parquet('{root}/samples/**/*.parquet', hive_partitioning = true,
                          union_by_name = true) s
        JOIN read_parquet('{root}/rides/**/*.parquet', hive_partitioning = true) r
          USING (ride_id)
        GROUP BY r.ride_id ORDER BY r.ride_id
        """
    ).fetchall()
    for (ride, n, peak, v), t in zip(rows, sorted(rides(), key=lambda t: t.ride_id), strict=True):
        assert ride == t.ride_id and n == len(t)
        assert peak == pytest.approx(np.nanmax(t.signals["recon.ws1_left.irr.z"]))
        assert v == pytest.approx(float(t.meta["ride"]["speed_mps"]))


def test_polars_reads_with_hive_partitions(dataset):
    lf = pl.scan_parquet(
        (dataset / "segments" / "**" / "*.parquet").as_posix(), hive_partitioning=True
    )
    df = (
        lf.filter((pl.col("vehicle") == "veh-2") & (pl.col("band") == "D1"))
        .sort(["signal", "segment_index"])
        .collect()
    )
    ref = pq.read_table(
        dataset / "segments/vehicle=veh-2/date=2026-01-01/veh-2-r000.parquet"
    ).to_pandas()
    ref = ref[ref.band == "D1"].sort_values(["signal", "segment_index"])
    np.testing.assert_array_equal(df["std_m"].to_numpy(), ref.std_m.to_numpy())
    assert df["time_start"].dtype == pl.Datetime("ns", "UTC")
    rides_df = pl.read_parquet(
        (dataset / "rides" / "**" / "*.parquet").as_posix(), hive_partitioning=True
    )
    assert sorted(rides_df["ride_id"].to_list()) == ["veh-1-r000", "veh-1-r001", "veh-2-r000"]


def test_pandas_reads_the_datasets(dataset):
    df = pd.read_parquet(dataset / "rides")
    assert sorted(df.ride_id) == ["veh-1-r000", "veh-1-r001", "veh-2-r000"]
    assert set(df.vehicle.astype(str)) == {"veh-1", "veh-2"}
    assert str(df.start_time.dtype) == "datetime64[ns, UTC]"
    seg = pd.read_parquet(dataset / "segments", filters=[("vehicle", "=", "veh-2")])
    d2 = seg[seg.band == "D2"]
    assert len(d2) and not d2.observable.any() and d2.std_m.isna().all()


def test_rides_row_summarises_the_ride(dataset):
    df = pd.read_parquet(dataset / "rides").set_index("ride_id")
    r = df.loc["veh-2-r000"]
    assert r.route_id == "route-a" and r.vehicle_id == "veh-2"
    assert r.duration_s == pytest.approx(30.0 - 1 / 150)
    assert r.distance_m == pytest.approx(30.0 * (30.0 - 1 / 150))
    assert r.speed_mean_mps == pytest.approx(30.0) and r.track_start_m == pytest.approx(50.0)
    assert r.coverage_d2 == pytest.approx(0.6) and r.model_sha256 == "f" * 64
    assert r.reconstructed and r.quality_ok and r.problem_count == 0
    assert r.dropped_messages == 3
    assert [m["method"] for m in r.methods] == ["miso", "miso"]


def test_re_export_replaces_the_rides_rows(tmp_path):
    z = random_profile(5)
    first = make_ride(z, duration_s=20.0)
    export_ride(first, tmp_path)
    second = make_ride(random_profile(6), duration_s=25.0, gaps=slice(10, 20))  # same ride id
    export_ride(second, tmp_path)
    export_ride(second, tmp_path)
    n = duckdb.sql(
        f"SELECT count(*) FROM read_parquet('{tmp_path.as_posix()}/samples/**/*.parquet')"
    ).fetchall()
    assert n == [(len(second),)]
    r = pd.read_parquet(tmp_path / "rides")
    assert len(r) == 1 and r.problem_count.iloc[0] == 1 and not r.quality_ok.iloc[0]
    # a ride whose start moved to another day leaves no stale file behind
    moved = dataclasses.replace(second, time=second.time + DAY)
    export_ride(moved, tmp_path)
    files = sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*.parquet"))
    assert all("date=2026-01-02" in f for f in files) and len(files) == 3


@pytest.mark.parametrize(
    ("vehicle", "ride"),
    [
        ("../../outside", "r1"),
        ("veh", "../../../outside"),
        ("/abs/olute", "/etc/passwd"),
        ("..", "."),
        ("veh=1/date=2000-01-01", "a\\..\\..\\b"),
        ("v\x00x", "r\nid"),
        ("fahrzeug-ä", "ride id with spaces"),
    ],
)
def test_unsafe_ids_cannot_escape_the_dataset(tmp_path, vehicle, ride):
    root = tmp_path / "ds"
    table = make_ride(random_profile(1), ride_id=ride, vehicle=vehicle, duration_s=5.0)
    written = export_ride(table, root)
    everything = [p for p in tmp_path.rglob("*") if p.is_file()]
    assert sorted(everything) == sorted(written)
    for p in written:
        rel = p.resolve().relative_to(root.resolve())
        assert len(rel.parts) == 4
        assert rel.parts[1] == f"vehicle={safe_name(vehicle, what='v')}"
        assert all(not part.startswith(".") for part in rel.parts)
    # the recorded ids are kept as they were
    assert pq.read_table(written[1]).column("ride_id").to_pylist() == [ride]


def test_distinct_unsafe_ids_stay_distinct_files():
    assert safe_name("a/b", what="ride") != safe_name("a_b", what="ride")
    assert safe_name("a_b", what="ride") == "a_b"
    assert safe_name("fals-01-r000", what="ride") == "fals-01-r000"


def _export_one(args: tuple[int, str]) -> list[str]:
    k, root = args
    t = make_ride(random_profile(k), ride_id=f"veh-p-r{k:03d}", vehicle="veh-p", duration_s=8.0)
    return [str(p) for p in export_ride(t, root)]


def test_parallel_processes_export_different_rides(tmp_path):
    with ProcessPoolExecutor(max_workers=2) as pool:
        done = list(pool.map(_export_one, [(k, str(tmp_path)) for k in range(6)]))
    assert len({p for d in done for p in d}) == 18
    r = duckdb.sql(
        f"SELECT count(DISTINCT ride_id), count(*) FROM "
        f"read_parquet('{tmp_path.as_posix()}/rides/**/*.parquet', hive_partitioning = true)"
    ).fetchall()
    assert r == [(6, 6)]


def _empty(table: RideTable) -> RideTable:
    return dataclasses.replace(
        table,
        time=table.time[:0],
        distance=table.distance[:0],
        signals=types.MappingProxyType({}),
        valid=types.MappingProxyType({}),
        units=types.MappingProxyType({}),
    )


def _without_ids(table: RideTable) -> RideTable:
    meta = {k: v for k, v in table.meta.items() if k not in ("ride_id", "source")}
    return dataclasses.replace(table, meta=types.MappingProxyType(meta))


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda t: t.to_arrow(), "export needs a RideTable, got Table"),
        (lambda t: "ride.parquet", "export needs a RideTable, got str"),
        (_empty, "ride veh-1-r000 has no samples to export"),
        (_without_ids, "ride has neither a ride_id in its metadata nor a source file name"),
    ],
)
def test_bad_tables_are_refused(tmp_path, make, match):
    with pytest.raises(InputError, match=match):
        export_ride(make(make_ride(random_profile(0), duration_s=2.0)), tmp_path)
    assert not list(tmp_path.rglob("*.parquet"))


def test_a_ride_without_id_is_named_after_its_source_file(tmp_path):
    table = _without_ids(make_ride(random_profile(0), duration_s=5.0))
    meta = {**table.meta, "source": {"name": "log-17.mcap"}}
    table = dataclasses.replace(table, meta=types.MappingProxyType(meta))
    files = export_ride(table, tmp_path)
    assert [f.name for f in files] == ["log-17.parquet"] * 3
    assert pd.read_parquet(tmp_path / "rides").ride_id.tolist() == ["log-17"]
    assert set(pd.read_parquet(tmp_path / "segments").ride_id) == {"log-17"}


def test_a_ride_without_speed_has_no_distance_and_no_segments(tmp_path):
    table = make_ride(random_profile(0), duration_s=5.0)
    signals = {k: v for k, v in table.signals.items() if k != "vehicle.speed"}
    valid = {k: v for k, v in table.valid.items() if k != "vehicle.speed"}
    table = dataclasses.replace(
        table,
        distance=np.full(len(table), np.nan),
        signals=types.MappingProxyType(signals),
        valid=types.MappingProxyType(valid),
    )
    export_ride(table, tmp_path)
    r = pd.read_parquet(tmp_path / "rides").iloc[0]
    assert pd.isna(r.distance_m) and pd.isna(r.speed_mean_mps) and pd.isna(r.track_end_m)
    s = pd.read_parquet(tmp_path / "samples")
    assert s.distance.isna().all() and s.track_position.isna().all()
    assert len(pd.read_parquet(tmp_path / "segments")) == 0


def test_samples_of_rides_with_different_signals_read_together(tmp_path):
    z = random_profile(0)
    full = make_ride(z, ride_id="a", duration_s=4.0)
    plain = make_ride(z, ride_id="b", duration_s=4.0)
    plain = dataclasses.replace(
        plain,
        signals=types.MappingProxyType({"vehicle.speed": plain.signals["vehicle.speed"]}),
        valid=types.MappingProxyType({"vehicle.speed": plain.valid["vehicle.speed"]}),
    )
    export_ride(full, tmp_path)
    export_ride(plain, tmp_path)
    glob = f"{tmp_path.as_posix()}/samples/**/*.parquet"
    got = duckdb.sql(
        f"SELECT ride_id, count(\"recon.ws1_left.irr.z\") AS n FROM read_parquet('{glob}', "
        "union_by_name = true) GROUP BY ride_id ORDER BY ride_id"
    ).fetchall()
    assert got == [("a", len(full)), ("b", 0)]
    df = pl.scan_parquet(glob, missing_columns="insert").collect()
    assert df.height == 2 * len(full)


HIDDEN_LOOKING = ["_r1", ".r2", "__r3", "-r4", "..r5", "r6"]


def test_every_written_row_is_read_back_by_pyarrow_dataset(tmp_path):
    """Ids that would make ``_x``/``.x`` files (which pyarrow, DuckDB and Polars skip)."""
    from axlebox.export import update_passes

    z = random_profile(3)
    written: list[Path] = []
    for k, ride in enumerate(HIDDEN_LOOKING):
        t = make_ride(
            z,
            ride_id=ride,
            vehicle="_veh" if k % 2 else ".veh",
            route_id="_line",
            true_start_m=20.0 * k,
            start_ns=T0 + k * 3_600_000_000_000,
            duration_s=30.0,
        )
        written += export_ride(t, tmp_path)
    passes = update_passes(tmp_path)
    assert len(passes) == 2  # the route of every ride has its pass tables
    written += passes
    for name in ("samples", "rides", "segments", "passes", "alignments"):
        mine = [p for p in written if p.relative_to(tmp_path).parts[0] == name]
        rows = sum(pq.read_metadata(p).num_rows for p in mine)
        got = ds.dataset(tmp_path / name, format="parquet", partitioning="hive")
        assert sorted(got.files) == sorted(str(p) for p in mine), name
        assert got.count_rows() == rows > 0, name
        assert all(not part.startswith(("_", ".")) for p in mine for part in p.parts[-3:])
    alignments = pq.read_table(passes[1])
    assert sorted(alignments.column("ride_id").to_pylist()) == sorted(HIDDEN_LOOKING)

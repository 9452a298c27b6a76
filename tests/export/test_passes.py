"""Several passes over one route: alignment recovers known odometry errors; statistics across
passes (mean, spread, trend)."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from axlebox.errors import AxleboxWarning, DataError, InputError
from axlebox.export import (
    ALIGNMENTS_COLUMNS,
    PASSES_COLUMNS,
    align_profiles,
    export_ride,
    export_rides,
    update_passes,
)
from axlebox.export.samples import track_start
from axlebox.export.segments import band_profile, position_grid

from .conftest import T0, make_ride, random_profile

DAY = 86_400 * 1_000_000_000


def d1_profile(table):
    pos = table.distance + track_start(table)
    name = "recon.ws1_left.irr.z"
    grid, z, _, _ = position_grid(pos, table.signals[name], table.valid[name])
    return grid, band_profile(z, dx=0.25, band=(3.0, 25.0))


@pytest.mark.parametrize("error_m", [-31.7, -4.1, 0.0, 2.35, 12.0, 44.9])
def test_alignment_recovers_a_known_offset(error_m):
    z = random_profile(1)
    ref = make_ride(z, true_start_m=0.0, duration_s=60.0)
    other = make_ride(z, true_start_m=400.0, start_error_m=error_m, duration_s=30.0)
    al = align_profiles(*d1_profile(ref), *d1_profile(other))
    assert al.aligned and al.correlation > 0.95
    assert al.offset_m == pytest.approx(-error_m, abs=0.05)
    assert abs(al.drift) < 1e-3


@pytest.mark.parametrize(
    ("error_m", "scale", "seconds"), [(8.0, 1.003, 90.0), (-25.0, 0.995, 200.0), (3.0, 1.01, 60.0)]
)
def test_alignment_recovers_offset_and_drift(error_m, scale, seconds):
    z = random_profile(1)
    ref = make_ride(z, true_start_m=0.0, duration_s=300.0)  # 6 km
    other = make_ride(
        z, true_start_m=300.0, start_error_m=error_m, odometry_scale=scale, duration_s=seconds
    )
    al = align_profiles(*d1_profile(ref), *d1_profile(other))
    assert al.aligned and al.correlation > 0.99
    # position = prior + offset + drift * d  with  prior = start + error + scale * d_true;
    # 200 s at 0.5 %: 20 m of drift by the end, tracked window by window
    assert al.offset_m == pytest.approx(-error_m, abs=0.05)
    assert al.drift == pytest.approx(1 / scale - 1, abs=2e-5)


def test_offsets_beyond_the_search_or_other_track_are_not_aligned():
    ref = make_ride(random_profile(1), duration_s=60.0)
    far = make_ride(random_profile(1), true_start_m=400.0, start_error_m=80.0, duration_s=30.0)
    assert not align_profiles(*d1_profile(ref), *d1_profile(far), max_shift_m=50.0).aligned
    other = make_ride(random_profile(9), true_start_m=400.0, duration_s=30.0)
    al = align_profiles(*d1_profile(ref), *d1_profile(other))
    assert not al.aligned and al.offset_m == 0.0 and al.correlation < 0.5


@pytest.fixture(scope="module")
def route(tmp_path_factory):
    """Five passes over route-a, one a day, the track getting worse by 10 % a day; odometry
    start errors known; one pass overlaps only another short pass (chained alignment)."""
    root = tmp_path_factory.mktemp("passes")
    base = random_profile(2)
    specs = [  # (true start, start error, duration)
        (0.0, 0.0, 100.0),  # 0-2000 m: the reference
        (300.0, 6.5, 50.0),
        (900.0, -17.25, 40.0),
        (1700.0, 3.0, 30.0),  # 1700-2300 m
        (2150.0, -9.0, 20.0),  # 2150-2550: overlaps the reference by < 50 m, pass 3 by 150 m
    ]
    tables = []
    for k, (start, err, dur) in enumerate(specs):

        def z(x, k=k):
            return (1 + 0.1 * k) * base(x)

        tables.append(
            make_ride(
                z,
                ride_id=f"veh-1-r{k:03d}",
                true_start_m=start,
                start_error_m=err,
                duration_s=dur,
                start_ns=T0 + k * DAY,
            )
        )
    tables.append(make_ride(base, ride_id="veh-1-other", route_id="route-b", duration_s=10.0))
    written = export_rides(tables, root)
    return root, specs, written


def test_export_rides_writes_rides_then_pass_tables(route):
    root, _, written = route
    assert len(written) == 6 * 3 + 2 * 2
    assert written[-4:] == [
        root / "passes/route=route-a/passes.parquet",
        root / "alignments/route=route-a/alignments.parquet",
        root / "passes/route=route-b/passes.parquet",
        root / "alignments/route=route-b/alignments.parquet",
    ]


def test_update_passes_recovers_the_known_start_errors(route):
    root, specs, _ = route
    al = pd.read_parquet(root / "alignments").sort_values("ride_id")
    al = al[al.route == "route-a"]
    assert list(pd.read_parquet(root / "alignments/route=route-a").columns) == [
        c.name for c in ALIGNMENTS_COLUMNS
    ]
    assert al.aligned.all()
    np.testing.assert_allclose(al.offset_m, [-e for _, e, _ in specs], atol=0.05)
    assert al.reference_ride_id.tolist()[:4] == ["veh-1-r000"] * 4
    assert al.reference_ride_id.iloc[4] == "veh-1-r003"  # chained through the overlapping pass


def test_passes_give_mean_spread_and_trend_per_segment(route):
    root, _, _ = route
    df = pd.read_parquet(root / "passes/route=route-a/passes.parquet", partitioning=None)
    assert list(df.columns) == [c.name for c in PASSES_COLUMNS]
    d1 = df[(df.band == "D1") & (df.signal == "recon.ws1_left.irr.z")].set_index("segment_index")
    seg = pd.read_parquet(root / "segments", filters=[("ride_id", "=", "veh-1-r000")])
    ref = seg[(seg.band == "D1") & (seg.signal == "recon.ws1_left.irr.z")].set_index(
        "segment_index"
    )
    # segment 2 (400-600 m) is seen by passes 0 and 1: amplitudes 1.0 and 1.1, one day apart
    row = d1.loc[2]
    assert row.passes == 2 and row.ride_ids.tolist() == ["veh-1-r000", "veh-1-r001"]
    s0 = ref.loc[2, "std_m"]
    assert row.std_min_m == pytest.approx(s0, rel=1e-3)
    assert row.std_max_m == pytest.approx(1.1 * s0, rel=2e-3)
    assert row.std_mean_m == pytest.approx(1.05 * s0, rel=2e-3)
    assert row.std_spread_m == pytest.approx(0.1 * s0 / np.sqrt(2), rel=0.03)
    assert row.std_trend_m_per_day == pytest.approx(0.1 * s0, rel=0.03)
    # a segment only the reference sees has no spread and no trend
    only = d1[d1.passes == 1]
    assert len(only) and only.std_spread_m.isna().all() and only.std_trend_m_per_day.isna().all()
    assert (d1.end_m - d1.start_m == 200.0).all()


def test_update_passes_replaces_its_files_and_selects_routes(route, tmp_path):
    root, _, _ = route
    before = pd.read_parquet(root / "passes/route=route-a/passes.parquet")
    assert update_passes(root, routes=["route-a"]) == [
        root / "passes/route=route-a/passes.parquet",
        root / "alignments/route=route-a/alignments.parquet",
    ]
    after = pd.read_parquet(root / "passes/route=route-a/passes.parquet")
    pd.testing.assert_frame_equal(before, after)
    assert update_passes(root, routes=["no-such-route"]) == []
    assert update_passes(root, segment_m=500.0, routes=["route-b"])[0].exists()
    assert (pd.read_parquet(root / "passes/route=route-b").segment_length_m == 500.0).all()


def test_rides_without_route_or_reconstruction_are_not_passes(tmp_path):
    export_ride(make_ride(random_profile(0), route_id=None, duration_s=5.0), tmp_path)
    assert update_passes(tmp_path) == []


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"segment_m": -5}, "segment_m must be a finite length of at least 1 m, got -5"),
        ({"max_shift_m": 0.0}, "max_shift_m must be > 0 m, got 0.0"),
    ],
)
def test_update_passes_bad_options(route, kwargs, match):
    with pytest.raises(InputError, match=match):
        update_passes(route[0], **kwargs)


def test_update_passes_needs_a_dataset(tmp_path):
    with pytest.raises(InputError, match=r"no rides dataset \(rides/\); export rides before"):
        update_passes(tmp_path / "nothing")


def test_a_ride_with_an_empty_route_id_is_refused_before_writing(tmp_path):
    with pytest.raises(InputError, match=r"^ride veh-1-r000: its route id is empty; give it"):
        export_ride(make_ride(random_profile(0), route_id=" ", duration_s=5.0), tmp_path)
    assert not list(tmp_path.rglob("*.parquet"))


def test_an_empty_route_row_already_in_the_dataset_does_not_stop_the_passes(tmp_path):
    export_ride(make_ride(random_profile(0), ride_id="r0", duration_s=20.0), tmp_path)
    export_ride(
        make_ride(random_profile(0), ride_id="r1", route_id=None, duration_s=20.0), tmp_path
    )
    # as an older version wrote it: the rides row of r1 with route_id ""
    (rides_file,) = tmp_path.glob("rides/*/*/r1.parquet")
    t = pq.read_table(rides_file)
    i = t.schema.get_field_index("route_id")
    t = t.set_column(i, t.schema.field(i), pa.array([""], t.schema.field(i).type))
    pq.write_table(t, rides_file)
    with pytest.warns(AxleboxWarning, match="1 rides with an empty route id left out of the pass"):
        written = update_passes(tmp_path)
    assert [p.parent.name for p in written] == ["route=route-a"] * 2


def test_incremental_updates_just_the_routes_whose_inputs_changed(tmp_path):
    base = random_profile(4)
    a = [make_ride(base, ride_id=f"a{k}", duration_s=30.0, start_ns=T0 + k * DAY) for k in (0, 1)]
    b = make_ride(base, ride_id="b0", route_id="route-b", duration_s=20.0)
    export_rides([*a, b], tmp_path)
    files = sorted(tmp_path.glob("passes/*/*.parquet")) + sorted(
        tmp_path.glob("alignments/*/*.parquet")
    )
    assert len(files) == 4
    stamps = {f: f.stat().st_mtime_ns for f in files}
    caches = sorted(tmp_path.glob(".cache/passes/*"))  # a glob of the datasets never meets them
    assert [c.name for c in caches] == ["route=route-a.cache", "route=route-b.cache"]
    assert not [f for f in tmp_path.rglob("*.parquet") if ".cache" in f.parts]
    # nothing changed: nothing is read or written
    assert update_passes(tmp_path, incremental=True) == []
    assert {f: f.stat().st_mtime_ns for f in files} == stamps
    # a ride of route-a exported again (its samples file is new): route-a only
    export_ride(make_ride(base, ride_id="a1", duration_s=30.0, start_ns=T0 + DAY), tmp_path)
    assert update_passes(tmp_path, incremental=True) == [
        tmp_path / "passes/route=route-a/passes.parquet",
        tmp_path / "alignments/route=route-a/alignments.parquet",
    ]
    # other options, or a table missing, rebuild the route
    assert len(update_passes(tmp_path, incremental=True, segment_m=100.0)) == 4
    (tmp_path / "alignments/route=route-b/alignments.parquet").unlink()
    assert update_passes(tmp_path, incremental=True, segment_m=100.0) == [
        tmp_path / "passes/route=route-b/passes.parquet",
        tmp_path / "alignments/route=route-b/alignments.parquet",
    ]
    # a new pass of route-b
    export_ride(make_ride(base, ride_id="b1", route_id="route-b", duration_s=20.0), tmp_path)
    assert [p.parent.name for p in update_passes(tmp_path, incremental=True)] == [
        "route=route-a",  # segment_m back to 200 m
        "route=route-a",
        "route=route-b",
        "route=route-b",
    ]
    assert update_passes(tmp_path, incremental=True) == []
    # what a rebuild of unchanged inputs gives is what was kept
    kept = pq.read_table(tmp_path / "passes/route=route-b/passes.parquet")
    update_passes(tmp_path, routes=["route-b"])
    assert pq.read_table(tmp_path / "passes/route=route-b/passes.parquet").equals(kept)


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(5, 300), st.integers(-60, 60), st.integers(0, 40))
def test_the_windowed_correlation_is_scipys_full_correlation_cut_to_its_lags(seed, size, lag, half):
    """The direct sums against scipy's FFT correlation of the whole arrays with b's mask cut
    to the span: the same lags, ρ and overlap counts (also where the lags run off the ends)."""
    from scipy.signal import correlate, correlation_lags

    from axlebox.export.passes import _ncc, _sums

    rng = np.random.default_rng(seed)
    a, b = rng.normal(size=size), rng.normal(size=size)
    ma = (rng.random(size) > 0.2).astype(float)
    mb = (rng.random(size) > 0.2).astype(float)
    s0 = int(rng.integers(0, size))
    s1 = int(rng.integers(s0, size + 1))
    lags, rho, n = _ncc(_sums(a, ma, b, mb), (s0, s1), (lag - half, lag + half))
    cut = np.zeros(size)
    cut[s0:s1] = mb[s0:s1]
    full = correlation_lags(size, size, mode="full")
    num = correlate(b * cut, a * ma, mode="full", method="direct")
    ea = correlate(cut, a * a * ma, mode="full", method="direct")
    eb = correlate(b * b * cut, ma, mode="full", method="direct")
    cnt = correlate(cut, ma, mode="full", method="direct")
    np.testing.assert_array_equal(lags, np.arange(lag - half, lag + half + 1))
    for i, ell in enumerate(lags):
        j = np.flatnonzero(full == ell)
        if not j.size:  # beyond any overlap: nothing counts
            assert n[i] == 0 and rho[i] == -np.inf
            continue
        assert n[i] == cnt[j[0]]
        den = np.sqrt(max(ea[j[0]], 0) * max(eb[j[0]], 0))
        if den > 0:
            assert rho[i] == pytest.approx(num[j[0]] / den, rel=1e-12, abs=1e-12)
        else:
            assert rho[i] == -np.inf


def _pass_tables(root):
    """The route's two tables, their metadata without the inputs' digest (which holds the
    samples files' modification times: another dataset's differ)."""
    out = []
    for kind in ("passes", "alignments"):
        t = pq.read_table(root / kind / "route=route-a" / f"{kind}.parquet")
        meta = json.loads(t.schema.metadata[b"axlebox"])
        assert len(meta.pop("inputs_sha256")) == 64
        out.append(t.replace_schema_metadata({b"axlebox": json.dumps(meta)}))
    return out


#: (day, true start, start error, duration, profile seed or None for the route's): passes of
#: route-a in the order nights bring them. Day 1 overlaps the reference by < 50 m and is
#: placed only through day 2 (a later sweep), then better through day 6; day 5 lies on another
#: track (never aligned); day 3 comes after day 8 (a rebuild); day 12 is longer than the
#: reference (a rebuild); day 14 meets its first candidate only in a later sweep.
_NIGHTS = [
    [(0, 0.0, 0.0, 100.0, None)],
    [(1, 2150.0, -9.0, 20.0, None)],
    [(2, 1700.0, 3.0, 30.0, None), (4, 300.0, 6.5, 50.0, None)],
    [(5, 500.0, 2.0, 30.0, 11)],
    [],
    [(6, 2000.0, 1.5, 25.0, None), (7, 900.0, -17.25, 40.0, None)],  # day 6 overlaps day 1
    [(8, 100.0, 2.0, 20.0, None)],
    [(3, 1200.0, 1.0, 20.0, None)],
    [(10, 1500.0, 4.0, 30.0, None), (12, 0.0, 5.0, 130.0, None)],
    [(13, 600.0, -3.0, 20.0, None)],
    [(14, 2750.0, 0.0, 20.0, 12)],  # past the reference's end, another track: no candidate
    [(15, 2400.0, 0.0, 35.0, None), ("14x", 1500.0, 1.0, 20.0, None)],  # day 14 tried in
    # sweep 2 as it overlaps day 15; day 14x starts with day 14 (a tie: the ride ids order them)
    [(16, 2700.0, 0.0, 30.0, None)],  # overlaps day 14 more: its first try is against this
    [(17, 800.0, 2.0, 30.0, None)],
    [(18, 1000.0, -2.0, 30.0, None)],
]


def test_incremental_tables_are_those_of_a_rebuild_bit_for_bit(tmp_path, monkeypatch):
    """Night after night, the incremental update gives the tables a rebuild from every pass
    gives, metadata included; it reads the new passes and a few candidates, not the route."""
    from axlebox.export import passes as passes_module

    base = random_profile(2)
    read: list[str] = []
    real = passes_module._read_pass

    def counting(row, f):
        read.append(str(row["ride_id"]))
        return real(row, f)

    monkeypatch.setattr(passes_module, "_read_pass", counting)
    nightly, rebuilt = tmp_path / "nightly", tmp_path / "rebuilt"
    for night, rides in enumerate(_NIGHTS):
        tables = []
        for day, start, err, dur, seed in rides:
            prof = base if seed is None else random_profile(seed)

            k = int(str(day).rstrip("x"))

            def z(x, prof=prof, k=k):
                return (1 + 0.05 * k) * prof(x)

            kw = {"true_start_m": start, "start_error_m": err, "duration_s": dur}
            start_ns = T0 + int(str(day).rstrip("x")) * DAY
            tables.append(make_ride(z, ride_id=f"d{day}", start_ns=start_ns, **kw))
        for root in (nightly, rebuilt):
            export_rides(tables, root, passes=False)
        read.clear()
        update_passes(nightly, incremental=True)
        seen = sorted(set(read))
        update_passes(rebuilt)
        for got, want in zip(_pass_tables(nightly), _pass_tables(rebuilt), strict=True):
            assert got.equals(want, check_metadata=True), f"night {night}"
        so_far = sum(map(len, _NIGHTS[: night + 1]))
        if night == 4:  # nothing new: nothing read
            assert seen == []
        if night in (7, 8):  # a pass before earlier ones, one longer than the reference
            assert len(seen) == so_far  # rebuilt
        if night == 9:  # day 13, its candidates and day 5 (never aligned: tried again)
            assert seen == ["d0", "d12", "d13", "d4", "d5"] and so_far == 12
    al = pq.read_table(nightly / "alignments/route=route-a/alignments.parquet").to_pandas()
    assert al.set_index("ride_id").loc["d5", "aligned"] == False  # noqa: E712
    assert al.set_index("ride_id").loc["d1", "aligned"] == True  # noqa: E712


def test_a_cache_that_does_not_match_is_not_used(tmp_path):
    from axlebox.export.pass_cache import cache_file

    base = random_profile(3)
    rides = [
        make_ride(base, ride_id=f"r{k}", duration_s=30.0, start_ns=T0 + k * DAY) for k in (0, 1)
    ]
    export_rides(rides, tmp_path)
    want = _pass_tables(tmp_path)
    cache = cache_file(tmp_path, "route-a")
    assert cache.is_file()
    cache.write_bytes(b"not parquet")  # an unreadable cache: a rebuild
    export_ride(make_ride(base, ride_id="r1", duration_s=30.0, start_ns=T0 + DAY), tmp_path)
    update_passes(tmp_path, incremental=True)
    for got, expect in zip(_pass_tables(tmp_path), want, strict=True):
        assert got.equals(expect, check_metadata=True)
    assert cache.read_bytes()[:4] == b"PAR1"  # written anew


def _two_nights(root, base):
    """A reference pass, then four shorter ones along it."""
    export_rides([make_ride(base, ride_id="r0", duration_s=40.0)], root)
    for k in range(1, 5):
        start = T0 + k * DAY
        ride = make_ride(
            base, ride_id=f"r{k}", true_start_m=150.0 * k, duration_s=10.0, start_ns=start
        )
        export_ride(ride, root)
    update_passes(root, incremental=True)


@pytest.mark.parametrize("where", ["data", "metadata"])
def test_a_damaged_cache_is_not_resumed(tmp_path, where, monkeypatch):
    """A flipped byte in the cache's rows (page checksums) or in its JSON (its SHA-256): the
    route is rebuilt from every pass, not resumed from the damaged numbers."""
    from axlebox.export import passes as passes_module
    from axlebox.export.pass_cache import cache_file

    base = random_profile(6)
    _two_nights(tmp_path, base)
    cache = cache_file(tmp_path, "route-a")
    raw = bytes(cache.read_bytes())
    if where == "data":  # a flip in the σ column's page that reads back as other numbers
        rows = pq.read_table(cache)
        chunk = pq.ParquetFile(cache).metadata.row_group(0).column(4)
        assert chunk.path_in_schema == "std_m"
        for k in range(
            chunk.data_page_offset, chunk.data_page_offset + chunk.total_compressed_size
        ):
            cache.write_bytes(raw[:k] + bytes([raw[k] ^ 0x01]) + raw[k + 1 :])
            try:
                if not pq.read_table(cache).equals(rows):
                    break
            except (OSError, pa.ArrowInvalid):
                continue
        else:
            pytest.fail("no flip of the page changed its numbers silently")
    else:  # the last digit of a number of the JSON: still JSON, another number
        i = raw.index(b'"ref_size": ') + len(b'"ref_size": ')
        while raw[i + 1 : i + 2].isdigit():
            i += 1
        cache.write_bytes(raw[:i] + bytes([raw[i] ^ 0x01]) + raw[i + 1 :])
    read: list[str] = []
    real = passes_module._read_pass
    monkeypatch.setattr(
        passes_module, "_read_pass", lambda r, f: read.append(r["ride_id"]) or real(r, f)
    )
    new = make_ride(base, ride_id="r5", true_start_m=40.0, duration_s=10.0, start_ns=T0 + 5 * DAY)
    export_ride(new, tmp_path)
    want = tmp_path.parent / f"want-{where}"
    _two_nights(want, base)
    export_ride(new, want)
    read.clear()
    update_passes(want, incremental=True)
    assert len(set(read)) < 6  # resumed where the cache is whole
    update_passes(want)
    read.clear()
    update_passes(tmp_path, incremental=True)
    assert sorted(set(read)) == [f"r{k}" for k in range(6)]  # rebuilt
    for got, expect in zip(_pass_tables(tmp_path), _pass_tables(want), strict=True):
        assert got.equals(expect, check_metadata=True)


def test_a_cache_of_other_code_is_not_resumed(tmp_path, monkeypatch):
    from axlebox.export import pass_cache
    from axlebox.export import passes as passes_module

    base = random_profile(7)
    _two_nights(tmp_path, base)
    other = {**pass_cache.numerics(), "code_sha256": "0" * 64}
    monkeypatch.setattr(passes_module, "numerics", lambda: other)
    read: list[str] = []
    real = passes_module._read_pass
    monkeypatch.setattr(
        passes_module, "_read_pass", lambda r, f: read.append(r["ride_id"]) or real(r, f)
    )
    assert len(update_passes(tmp_path, incremental=True)) == 2  # other code: the tables anew
    assert sorted(set(read)) == [f"r{k}" for k in range(5)]  # from every pass


def test_two_rides_of_a_route_with_one_ride_id_are_refused_the_others_updated(tmp_path):
    base = random_profile(8)
    export_rides(
        [
            make_ride(base, ride_id="r0", vehicle="veh-1", duration_s=30.0),
            make_ride(base, ride_id="r0", vehicle="veh-2", duration_s=20.0, start_ns=T0 + DAY),
            make_ride(base, ride_id="b0", route_id="route-b", duration_s=20.0),
        ],
        tmp_path,
        passes=False,
    )
    with pytest.raises(
        DataError,
        match=r"pass tables not updated for route 'route-a': ride id 'r0' belongs to rides of "
        r"vehicles veh-1, veh-2; .* \(the other routes were updated\)",
    ):
        update_passes(tmp_path, incremental=True)
    assert (tmp_path / "passes/route=route-b/passes.parquet").is_file()
    assert not (tmp_path / "passes/route=route-a").exists()

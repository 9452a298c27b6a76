"""Segment statistics against hand computations on profiles of known band content."""

from __future__ import annotations

import numpy as np
import pytest

from axlebox.errors import InputError
from axlebox.export import (
    DEFAULT_THRESHOLDS,
    SEGMENTS_COLUMNS,
    Thresholds,
    ride_segments,
    segment_stats,
)
from axlebox.process.invert import EN13848_BANDS

from .conftest import make_ride

# one sinusoid per EN 13848 band, each a whole number of periods in a 200 m segment
WAVES = {"D1": (10.0, 1.0e-3), "D2": (50.0, 2.0e-3), "D3": (100.0, 2.0e-3)}


def three_bands(x: np.ndarray) -> np.ndarray:
    return sum(a * np.sin(2 * np.pi * x / lam) for lam, a in WAVES.values())


def test_segment_stats_hand_computation():
    x = np.arange(0.0, 600.0, 0.25)
    z = 1e-3 * np.sin(2 * np.pi * x / 8.0) + 0.5e-3  # offset: statistics are about the mean
    z[(x >= 400) & (x < 410)] = 1e-2  # a 10 m bump in the last segment
    use = np.ones(x.size, bool)
    use[(x >= 250) & (x < 350)] = False  # half of segment 1 unusable: still enough
    s = segment_stats(x, z, segment_m=200.0, usable=use)
    assert s.index.tolist() == [0, 1, 2]
    assert s.start_m.tolist() == [0.0, 200.0, 400.0]
    assert s.coverage.tolist() == [1.0, 0.5, 1.0]
    for k in range(3):
        seg = z[(x >= 200 * k) & (x < 200 * (k + 1)) & use]
        assert s.std[k] == pytest.approx(np.sqrt(np.mean((seg - seg.mean()) ** 2)), rel=1e-12)
        assert s.mean_to_peak[k] == pytest.approx(np.max(np.abs(seg - seg.mean())), rel=1e-12)
    assert s.std[0] == pytest.approx(1e-3 / np.sqrt(2), rel=1e-9)
    assert s.mean_to_peak[0] == pytest.approx(1e-3, rel=1e-9)


def test_segments_below_half_coverage_have_no_statistics():
    x = np.arange(0.0, 300.0, 0.25)
    s = segment_stats(x, np.sin(x), segment_m=200.0)
    assert s.coverage[1] == pytest.approx(0.5)
    x = np.arange(0.0, 299.0, 0.25)
    s = segment_stats(x, np.sin(x), segment_m=200.0)
    assert s.coverage[1] < 0.5 and np.isnan(s.std[1]) and np.isnan(s.mean_to_peak[1])


def test_ride_segments_recover_each_band_of_a_known_profile():
    table = make_ride(three_bands, speed_mps=20.0, duration_s=120.0)  # 0-2400 m
    seg = ride_segments(table, segment_m=200.0).to_pandas()
    assert list(seg.columns) == [c.name for c in SEGMENTS_COLUMNS]
    assert set(seg.signal) == {"recon.ws1_left.irr.z", "recon.ws1_right.irr.z"}
    left = seg[seg.signal == "recon.ws1_left.irr.z"]
    for band, (_lam, a) in WAVES.items():
        rows = left[left.band == band]
        assert rows.segment_index.tolist() == list(range(12))
        lo, hi = EN13848_BANDS[band]
        assert (rows.band_min_m == lo).all() and (rows.band_max_m == hi).all()
        inner = rows[(rows.start_m >= 2 * hi) & (rows.end_m <= 2400 - 2 * hi)]
        assert len(inner) >= 8
        # the other two sinusoids are filtered out: sigma = a/sqrt(2), mean-to-peak = a
        np.testing.assert_allclose(inner.std_m, a / np.sqrt(2), rtol=0.02)
        np.testing.assert_allclose(inner.mean_to_peak_m, a, rtol=0.02)
        assert (inner.coverage == 1.0).all()
        # filter transients: twice the band's longest wavelength at each end is left out
        first = rows.iloc[0]
        assert first.coverage == pytest.approx(max(0.0, 1 - 2 * hi / 200.0))
    assert (seg.position_source == "track_start_m").all()
    assert seg.speed_mps.dropna().to_numpy() == pytest.approx(20.0)


def test_unobservable_bands_are_marked_with_nulls_not_numbers():
    cov = {"D1": 1.0, "D2": 0.5, "D3": 0.0}
    seg = ride_segments(make_ride(three_bands, duration_s=60.0, coverage=cov)).to_pandas()
    d1 = seg[seg.band == "D1"]
    assert d1.observable.all() and d1.std_m.notna().any()
    for band in ("D2", "D3"):
        rows = seg[seg.band == band]
        assert not rows.observable.any()
        assert rows.std_m.isna().all() and rows.mean_to_peak_m.isna().all()
        assert rows.exceeds_std.isna().all() and rows.exceeds_mean_to_peak.isna().all()
        assert (rows.band_coverage == cov[band]).all()


def test_no_observability_metadata_means_nothing_is_observable():
    table = make_ride(three_bands, duration_s=30.0)
    meta = dict(table.meta)
    meta["reconstruction"] = {**meta["reconstruction"], "observable": None}
    import dataclasses
    import types

    table = dataclasses.replace(table, meta=types.MappingProxyType(meta))
    seg = ride_segments(table).to_pandas()
    assert len(seg) and not seg.observable.any() and seg.std_m.isna().all()
    assert seg.band_coverage.isna().all()


def test_exceedance_flags_follow_the_thresholds():
    table = make_ride(three_bands, duration_s=60.0)
    th = {"D1": Thresholds(std_m=0.5e-3, mean_to_peak_m=2e-3)}  # sigma 0.71 mm, peak 1 mm
    seg = ride_segments(table, thresholds=th).to_pandas()
    d1 = seg[(seg.band == "D1") & seg.std_m.notna()]
    assert d1.exceeds_std.all() and not d1.exceeds_mean_to_peak.any()
    assert (d1.std_limit_m == 0.5e-3).all() and (d1.mean_to_peak_limit_m == 2e-3).all()
    d2 = seg[(seg.band == "D2") & seg.std_m.notna()]
    assert d2.exceeds_std.isna().all() and d2.std_limit_m.isna().all()
    default = ride_segments(table).to_pandas()
    assert (default[default.band == "D1"].std_limit_m == DEFAULT_THRESHOLDS["D1"].std_m).all()


def test_segment_length_is_configurable():
    table = make_ride(three_bands, duration_s=30.0)  # 600 m
    seg = ride_segments(table, segment_m=25.0).to_pandas()
    d1 = seg[(seg.band == "D1") & (seg.signal == "recon.ws1_left.irr.z")]
    assert len(d1) == 24 and (d1.end_m - d1.start_m == 25.0).all()


def test_gaps_are_left_out_of_the_statistics():
    table = make_ride(three_bands, duration_s=60.0, gaps=slice(3000, 3300))  # 400-440 m
    seg = ride_segments(table).to_pandas()
    d1 = seg[(seg.band == "D1") & (seg.signal == "recon.ws1_left.irr.z")]
    row = d1[d1.segment_index == 2].iloc[0]  # 400-600 m, 40 m invalid
    assert row.coverage == pytest.approx(0.8, abs=0.01)


def test_a_ride_table_without_reconstruction_has_no_segment_rows():
    table = make_ride(three_bands, duration_s=10.0)
    import dataclasses
    import types

    plain = dataclasses.replace(
        table,
        signals=types.MappingProxyType({"vehicle.speed": table.signals["vehicle.speed"]}),
        valid=types.MappingProxyType({"vehicle.speed": table.valid["vehicle.speed"]}),
    )
    out = ride_segments(plain)
    assert out.num_rows == 0 and out.schema.names == [c.name for c in SEGMENTS_COLUMNS]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"segment_m": 0.0}, "segment_m must be a finite length of at least 1 m, got 0.0"),
        ({"segment_m": float("nan")}, "segment_m must be a finite length"),
        ({"segment_m": "long"}, "segment_m must be a number of metres, got 'long'"),
        ({"thresholds": {"D4": Thresholds()}}, "unknown band 'D4' in thresholds"),
        ({"thresholds": {"D1": 0.002}}, r"thresholds\['D1'\] must be Thresholds"),
        ({"thresholds": {"D1": Thresholds(std_m=-1.0)}}, r"thresholds\['D1'\].std_m must be > 0"),
        ({"thresholds": [1, 2]}, "thresholds must map band names to Thresholds, got list"),
    ],
)
def test_bad_options_are_refused(kwargs, match):
    with pytest.raises(InputError, match=match):
        ride_segments(make_ride(three_bands, duration_s=5.0), **kwargs)


def test_segment_stats_bad_shapes():
    with pytest.raises(InputError, match=r"one shape \(n,\), got \(3,\), \(2,\)"):
        segment_stats(np.arange(3.0), np.arange(2.0), segment_m=200.0)
    with pytest.raises(InputError, match=r"usable must have shape \(3,\), got \(2,\)"):
        segment_stats(np.arange(3.0), np.arange(3.0), segment_m=200.0, usable=np.ones(2, bool))

"""Grid, interpolation kinds, gaps, timing report, distance."""

from __future__ import annotations

import numpy as np
import pytest

from axlebox.ingest.align import (
    choose_times,
    integrate_distance,
    interpolate,
    interpolate_many,
    make_grid,
    timing,
)

MS = 1_000_000


def test_grid_is_uniform_and_inclusive() -> None:
    g = make_grid(0, 1_000_000_000, 150.0, max_samples=1000).time
    assert g.shape == (151,) and g[0] == 0 and g[-1] == 1_000_000_000
    assert set(np.diff(g).tolist()) <= {6_666_666, 6_666_667}
    with pytest.raises(ValueError, match="exceeds the limit of 10"):
        make_grid(0, 1_000_000_000, 150.0, max_samples=10)


@pytest.mark.parametrize("kind", ["linear", "previous", "nearest"])
def test_interpolation_kinds(kind: str) -> None:
    ts = np.array([0, 10, 20]) * MS
    v = np.array([0.0, 1.0, 3.0])
    grid = np.array([-5, 0, 4, 6, 10, 15, 20, 25]) * MS
    out, ok = interpolate(ts, v, grid, kind, 50 * MS)
    assert ok.tolist() == [False, True, True, True, True, True, True, False]
    want = {
        "linear": [0.0, 0.4, 0.6, 1.0, 2.0, 3.0],
        "previous": [0.0, 0.0, 0.0, 1.0, 1.0, 3.0],
        "nearest": [0.0, 0.0, 1.0, 1.0, 3.0, 3.0],
    }[kind]
    np.testing.assert_allclose(out[ok], want)
    assert np.isnan(out[~ok]).all()
    many = interpolate_many(ts, [v, 2 * v], [kind, kind], grid, 50 * MS)
    np.testing.assert_array_equal(many[0][0], out)
    np.testing.assert_array_equal(many[1][0], 2 * out)
    np.testing.assert_array_equal(many[0][1], ok)


def test_no_interpolation_across_a_gap() -> None:
    ts = np.array([0, 10, 100, 110]) * MS
    v = np.array([1.0, 2.0, 3.0, 4.0])
    grid = np.arange(0, 111, 5) * MS
    out, ok = interpolate(ts, v, grid, "linear", 20 * MS)
    inside = (grid > 10 * MS) & (grid < 100 * MS)
    assert not ok[inside].any() and ok[~inside].all()
    ((m_out, m_ok),) = interpolate_many(ts, [v], ["linear"], grid, 20 * MS)
    np.testing.assert_array_equal(m_ok, ok)
    np.testing.assert_array_equal(m_out, out)


def test_nan_samples_count_as_missing() -> None:
    ts = np.array([0, 10, 20, 30]) * MS
    v = np.array([0.0, np.nan, 2.0, 3.0])
    grid = np.array([5, 15, 25]) * MS
    out, ok = interpolate(ts, v, grid, "linear", 25 * MS)
    np.testing.assert_allclose(out, [0.5, 1.5, 2.5])
    out, ok = interpolate(ts, v, grid, "linear", 15 * MS)
    assert ok.tolist() == [False, False, True]


def test_single_sample_and_empty() -> None:
    grid = np.array([0, 10, 20]) * MS
    out, ok = interpolate(np.array([10 * MS]), np.array([7.0]), grid, "linear", MS)
    assert ok.tolist() == [False, True, False] and out[1] == 7.0
    out, ok = interpolate(np.zeros(0, np.int64), np.zeros(0), grid, "linear", MS)
    assert not ok.any()


def test_unknown_interpolation() -> None:
    with pytest.raises(ValueError, match="interpolation must be linear, previous or nearest"):
        interpolate(np.array([0, 1]), np.array([0.0, 1.0]), np.array([0]), "cubic", 10)


def test_timing_report() -> None:
    period = 10 * MS
    t = np.arange(20) * period
    t = np.delete(t, [5, 6])  # two dropped
    t[10] += MS // 2  # jitter
    t = np.insert(t, 3, t[3])  # a duplicate
    t[[7, 8]] = t[[8, 7]]  # out of order
    order, tim = timing(t, t - 5 * MS, "header")
    assert tim.samples == t.size and tim.dropped == 2 and tim.duplicates == 1
    assert tim.outliers == 0
    assert tim.out_of_order == 1 and tim.clock_jumps == 0
    assert tim.max_jitter_s == pytest.approx(0.5e-3)
    assert tim.median_period_s == pytest.approx(0.01)
    assert (np.diff(t[order]) > 0).all()


def test_clock_jumps_are_steps_in_the_offset_to_log_time() -> None:
    log = np.arange(100) * 10 * MS
    header = log.copy()
    header[50:] += 2_000 * MS  # the sensor clock jumps by 2 s
    _, tim = timing(header, log, "header")
    assert tim.clock_jumps == 1


def test_choose_times() -> None:
    h, p, lg = np.array([5, 6]), np.array([3, 4]), np.array([1, 2])
    assert choose_times(h, p, lg, "header")[1] == "header"
    assert choose_times(None, p, lg, "header")[1] == "publish_time"
    assert choose_times(np.array([0, 0]), np.array([0, 0]), lg, "header")[1] == "log_time"
    assert choose_times(h, p, lg, "log_time")[1] == "log_time"
    with pytest.raises(ValueError, match="time_source must be one of"):
        choose_times(h, p, lg, "gps")


def test_distance_from_speed() -> None:
    t = np.arange(0, 1501) * (10**9 // 150)
    v = np.full(t.shape, 20.0)
    ok = np.ones(t.shape, bool)
    d = integrate_distance(t, v, ok)
    assert d[0] == 0.0 and d[-1] == pytest.approx(20.0 * t[-1] * 1e-9)
    ok[100:200] = False
    v2 = v.copy()
    v2[~ok] = np.nan
    np.testing.assert_allclose(integrate_distance(t, v2, ok), d)
    assert np.isnan(integrate_distance(t, v, np.zeros(t.shape, bool))).all()


def test_isolated_wild_stamps_are_outliers() -> None:
    log = np.arange(200) * 10 * MS
    header = log - 2 * MS
    header[50] += 3600 * 10**9  # one flipped bit: an hour later
    order, tim = timing(header, log, "header")
    assert tim.outliers == 1 and 50 not in order.tolist() and order.size == 199
    step = log.copy()
    step[100:] += 5 * 10**9  # a real clock step: half the samples, kept
    order, tim = timing(step, log, "header")
    assert tim.outliers == 0 and tim.clock_jumps == 1 and order.size == 200

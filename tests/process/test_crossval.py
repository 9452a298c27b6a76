"""Cross-validation from sufficient statistics equals the direct computation: each fold's ridge
solution is the one ``lstsq`` finds on the training rides alone, and each score is the Pearson
correlation of the held-out ride's reconstruction, computed sample by sample."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from axlebox.errors import InputError
from axlebox.process import crossval
from axlebox.process.crossval import RIDGE_PATH, ride_folds, ride_stats, ridge_cv
from axlebox.process.fitbase import banded_lagged, bandpass_rows
from axlebox.process.miso import LaggedFeatures


def _rides(seed: int, n_rides: int = 4, p: int = 6) -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    theta = rng.normal(size=p)
    out = []
    for r in range(n_rides):
        n = 200 + 37 * r
        f = rng.normal(size=(n, p)) * rng.uniform(0.5, 3.0, p)
        out.append((f, f @ theta + 0.5 * rng.normal(size=n) + 3.0))
    return out


def _direct(train, lam):
    """Ridge with columns standardised on the training rides: the textbook normal equations."""
    f = np.vstack([x for x, _ in train])
    scale = f.std(axis=0)
    f = f / scale
    u = np.concatenate([y - y.mean() for _, y in train])
    a = f.T @ f + lam * f.shape[0] * np.eye(f.shape[1])
    return np.linalg.solve(a, f.T @ u), scale


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fold_solutions_and_scores_equal_the_direct_computation(seed: int) -> None:
    rides = _rides(seed)
    keeps = [np.arange(len(y)) % 7 != 0 for _, y in rides]  # some rows not scored
    stats = [ride_stats(f, {"u": (y, k)}) for (f, y), k in zip(rides, keeps, strict=True)]
    folds = ride_folds([1.0, 2.0, 3.0, 4.0])
    lambdas = (1e-6, 1e-3, 1e-1, 3.0)
    (fit,) = ridge_cv(stats, folds, ["u"], lambdas=lambdas).values()
    for f_i, (held,) in enumerate(folds):
        train = [rides[i] for i in range(len(rides)) if i != held]
        f_held, u_held = rides[held]
        for j, lam in enumerate(lambdas):
            theta, scale = _direct(train, lam)
            pred = (f_held / scale) @ theta
            keep = keeps[held]
            r = np.corrcoef(pred[keep], u_held[keep])[0, 1]
            assert fit.scores[f_i, j] == pytest.approx(r, abs=1e-9)
        theta, scale = _direct(train, lambdas[fit.best])
        np.testing.assert_allclose(fit.weights[f_i], theta)
        np.testing.assert_allclose(fit.scales[f_i], scale)
        train_u = np.concatenate([y for _, y in train])
        assert fit.offsets[f_i] == pytest.approx(train_u.mean())
    assert fit.best == int(np.argmax(fit.scores.mean(axis=0)))


def test_a_column_subset_is_the_smaller_feature_set() -> None:
    rides = _rides(5, p=8)
    stats = [ride_stats(f, {"u": (y, np.ones(len(y), bool))}) for f, y in rides]
    cols = np.array([0, 2, 5])
    sub = [ride_stats(f[:, cols], {"u": (y, np.ones(len(y), bool))}) for f, y in rides]
    folds = ride_folds([1.0, 2.0, 3.0, 4.0])
    a = ridge_cv(stats, folds, ["u"], columns=cols)["u"]
    b = ridge_cv(sub, folds, ["u"])["u"]
    np.testing.assert_allclose(a.scores, b.scores, atol=1e-12)


def test_scores_on_other_versions_of_features_and_input() -> None:
    """``scored``: the score of a filtered version (here: every value doubled, then shifted)."""
    f, y = _rides(3)[0]
    plain = ride_stats(f, {"u": (y, np.ones(len(y), bool))})
    other = ride_stats(f, {"u": (y, np.ones(len(y), bool))}, {"u": (2 * f + 1, 2 * y + 5)})
    np.testing.assert_array_equal(plain.rhs["u"], other.rhs["u"])
    np.testing.assert_allclose(other.kcross["u"], (2 * f + 1).T @ (2 * y + 5))


@pytest.mark.parametrize(
    ("n", "lags", "band"),
    [
        (30_000, 10, (0.8, 6.7)),
        (20_000, 0, (0.4, 3.0)),
        (20_000, 10, (2.0, 4.0)),  # a narrow band rings longer than its low corner's periods
        (3000, 5, (0.8, 6.7)),
    ],
)
def test_band_passed_lagged_rows_are_the_band_passed_matrix(n, lags, band) -> None:
    """:class:`BandedLagged` (end zones exact, the rest the lags of the band-passed base) gives
    the band-passed lagged matrix to rounding, in any pieces; a short ride is all end zone."""
    rng = np.random.default_rng(n + lags)
    base = np.cumsum(rng.normal(size=(n, 4)), axis=0) * 0.01 + rng.normal(size=(n, 4)) + 5.0
    lagged = LaggedFeatures(base, lags)
    ref = bandpass_rows(lagged.whole(), 150.0, band)
    banded = banded_lagged(lagged, 150.0, band)
    assert banded.shape == ref.shape
    whole = banded.rows(slice(0, n))
    assert np.abs(whole - ref).max() < 1e-12 * np.abs(ref).max()
    pieces = np.vstack([banded.rows(slice(a, min(a + 777, n))) for a in range(0, n, 777)])
    np.testing.assert_array_equal(pieces, whole)
    inner = LaggedFeatures(bandpass_rows(base, 150.0, band), lags).whole()
    if 2 * banded.head.shape[0] < n and lags:  # near the ends lag and band-pass do not commute
        assert np.abs(inner - ref)[: lags + 10].max() > 1e-6 * np.abs(ref).max()
    elif lags:
        assert banded.head.shape[0] == n and banded.tail.shape[0] == 0


@pytest.mark.parametrize("lags", [0, 3])
def test_statistics_summed_by_windows_equal_the_whole_matrix(lags: int, monkeypatch) -> None:
    """Lagged features summed window by window (never the whole matrix) give the statistics of
    the lagged matrix itself: its rows exactly, every sum to rounding; masks that drop few rows
    of a window and masks that drop most, a target scored on another input."""
    rng = np.random.default_rng(lags)
    n, k = 500, 4
    base = rng.normal(size=(n, k)) * rng.uniform(0.5, 3.0, k) + rng.normal(size=k)
    lagged = LaggedFeatures(base, lags)
    whole = lagged.whole()
    assert whole.shape == lagged.shape == (n, k * (2 * lags + 1))
    for a, b in [(0, 7), (3, 40), (n - 5, n), (0, n), (n, n)]:
        np.testing.assert_array_equal(lagged.rows(slice(a, b)), whole[a:b])
    np.testing.assert_array_equal(lagged.columns(slice(0, whole.shape[1])), whole)
    short = LaggedFeatures(base[:3], 4)  # lags beyond the ride: zeros, not wrapped rows
    np.testing.assert_array_equal(short.columns(slice(0, short.shape[1])), short.whole())
    if lags:  # zeros beyond the ride's ends, the base shifted inside
        np.testing.assert_array_equal(whole[:lags, :k], 0.0)
        np.testing.assert_array_equal(whole[lags:, :k], base[: n - lags])
    y = whole @ rng.normal(size=whole.shape[1]) + rng.normal(size=n)
    few = np.ones(n, bool)
    few[::11] = False
    many = np.zeros(n, bool)
    many[100:130] = True
    targets = {"a": (y, few), "b": (2 * y + 1, many), "c": (y - 3, few)}
    scored = {"c": (lagged, y + 0.5)}
    monkeypatch.setattr(crossval, "STATS_ROWS", 37)  # many windows, the last one short
    got = ride_stats(lagged, targets, scored)
    ref = ride_stats(whole, targets, {"c": (whole, y + 0.5)})
    for field in ("gram", "s1", "s2"):
        np.testing.assert_allclose(getattr(got, field), getattr(ref, field), rtol=1e-12, atol=1e-9)
    for field in ("rhs", "kgram", "ks1", "kcross"):
        for name in targets:
            np.testing.assert_allclose(
                getattr(got, field)[name], getattr(ref, field)[name], rtol=1e-12, atol=1e-9
            )
    assert got.n == ref.n and got.kn == ref.kn and got.usum == ref.usum
    assert got.ku1 == ref.ku1 and got.ku2 == ref.ku2
    assert not np.allclose(got.kgram["a"], got.kgram["b"])  # the masks differ: the test can fail


def test_the_path_spans_ten_decades() -> None:
    assert RIDGE_PATH[0] == pytest.approx(1e-9) and RIDGE_PATH[-1] == pytest.approx(10.0)
    assert len(RIDGE_PATH) == 31


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0.0, 50.0), min_size=2, max_size=30), st.integers(2, 8))
def test_folds_partition_the_rides_by_whole_rides(speeds: list[float], k: int) -> None:
    folds = ride_folds(speeds, max_folds=k)
    flat = sorted(i for f in folds for i in f)
    assert flat == list(range(len(speeds)))  # every ride held out exactly once
    assert len(folds) == min(len(speeds), k)
    if len(speeds) > k:  # round-robin by speed: fold sizes differ by at most one
        sizes = [len(f) for f in folds]
        assert max(sizes) - min(sizes) <= 1


def test_folds_need_two_rides() -> None:
    with pytest.raises(InputError, match="at least 2 rides"):
        ride_folds([1.0])


@settings(max_examples=100, deadline=None)
@given(st.lists(st.booleans(), min_size=1, max_size=60), st.integers(0, 8))
def test_within_reach_is_the_window_rule(ok: list[bool], reach: int) -> None:
    from axlebox.process.tables import within_reach

    a = np.array(ok)
    got = within_reach(a, reach)
    want = [
        t - reach >= 0 and t + reach < a.size and bool(a[t - reach : t + reach + 1].all())
        for t in range(a.size)
    ]
    assert got.tolist() == want

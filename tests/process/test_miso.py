import numpy as np
import pytest
from scipy import signal

from axlebox.errors import InputError
from axlebox.process import miso
from axlebox.process.miso import (
    FeatureSpec,
    MisoInverse,
    feature_matrix,
    fit_miso,
    normal_equations,
)

FS = 150.0


def _rides(n_rides=4, n=3000, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n_rides):
        x = {f"c{i}": signal.lfilter([1.0], [1, -0.5], rng.normal(size=n)) for i in range(3)}
        out.append((x, np.full(n, 20.0)))
    return out


def test_lagged_columns_are_shifted_copies():
    x = {"a": np.arange(10.0)}
    spec = FeatureSpec(("a",), kinds=("acc",), lags=2)
    f = feature_matrix(x, np.full(10, 20.0), spec, fs=FS)
    centred = np.arange(10.0) - 4.5
    # columns: lag -2, -1, 0, +1, +2 → x(t-2) … x(t+2), zeros beyond the ends
    np.testing.assert_array_equal(f[:, 2], centred)
    np.testing.assert_array_equal(f[2:, 0], centred[:-2])
    np.testing.assert_array_equal(f[:2, 0], [0, 0])
    np.testing.assert_array_equal(f[:-2, 4], centred[2:])


def test_recovers_a_two_sided_fir_from_three_channels():
    h = {"c0": [0.5, 1.0, -0.3], "c1": [0.0, -2.0, 0.7], "c2": [0.2, 0.0, 0.1]}  # lags -1, 0, +1
    data = []
    for x, v in _rides():
        u = sum(np.convolve(x[c], h[c][::-1], mode="same") for c in h) + 7.0
        data.append((x, v, u))
    spec = FeatureSpec(tuple(h), kinds=("acc",), lags=1)
    inv = fit_miso(data[:3], spec, ridge=0.0, fs=FS)
    x, v, u = data[3]
    # channels enter mean-removed per ride (offsets, gravity): compare the dynamic parts
    u_hat = inv.apply_channels(x, v, fs=FS)
    np.testing.assert_allclose((u_hat - u_hat.mean())[1:-1], (u - u.mean())[1:-1], atol=1e-3)
    assert inv.offset == pytest.approx(np.mean([d[2].mean() for d in data[:3]]))


def test_integrated_features_span_what_a_short_fir_cannot():
    """A displacement-driven target (spring force): acc-only FIR fails, disp features do not."""
    rides = []
    for x, v in _rides(seed=3):
        sos = signal.butter(2, 0.3, "highpass", fs=FS, output="sos")
        disp = signal.sosfiltfilt(
            sos, np.cumsum(signal.sosfiltfilt(sos, np.cumsum(x["c0"] - x["c0"].mean()) / FS)) / FS
        )
        rides.append((x, v, 1e6 * disp))
    acc_only = fit_miso(
        rides[:3], FeatureSpec(("c0", "c1", "c2"), kinds=("acc",), lags=5), ridge=1e-6, fs=FS
    )
    full = fit_miso(rides[:3], FeatureSpec(("c0", "c1", "c2"), lags=5), ridge=1e-6, fs=FS)
    x, v, u = rides[3]
    r_acc = np.corrcoef(acc_only.apply_channels(x, v, fs=FS), u)[0, 1]
    r_full = np.corrcoef(full.apply_channels(x, v, fs=FS), u)[0, 1]
    assert r_full > 0.99
    assert r_acc < r_full - 0.2


def test_normal_equations_equal_least_squares():
    spec = FeatureSpec(("c0", "c1"), kinds=("acc", "vel"), lags=2)
    rides = _rides(n_rides=2, n=500)
    rng = np.random.default_rng(5)
    feats = [feature_matrix(x, v, spec, fs=FS) for x, v in rides]
    us = [rng.normal(size=500) for _ in rides]
    inv = normal_equations(((f, {"u": u}) for f, u in zip(feats, us, strict=True)), spec).solve(
        "u", 0.0
    )
    phi = np.vstack(feats) / inv.scale
    y = np.concatenate([u - u.mean() for u in us])
    ref = np.linalg.lstsq(phi, y, rcond=None)[0]
    np.testing.assert_allclose(inv.coef, ref, rtol=1e-4, atol=1e-6)


def test_round_trip_dict():
    x, v = _rides(n_rides=1, n=400)[0]
    inv = fit_miso([(x, v, x["c0"] * 2)], FeatureSpec(("c0", "c1", "c2"), lags=1), fs=FS)
    again = MisoInverse.from_dict(inv.to_dict())
    np.testing.assert_array_equal(
        again.apply_channels(x, v, fs=FS), inv.apply_channels(x, v, fs=FS)
    )


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: FeatureSpec(()), "at least one channel"),
        (lambda: FeatureSpec(("a",), kinds=("jerk",)), "feature kinds must be among"),
        (lambda: FeatureSpec(("a",), lags=-1), "lags must be >= 0"),
        (
            lambda: feature_matrix({"a": np.ones(50)}, np.ones(50), FeatureSpec(("b",)), fs=FS),
            "lacks the channels b",
        ),
        (
            lambda: feature_matrix(
                {"a": np.r_[np.ones(49), np.nan]}, np.ones(50), FeatureSpec(("a",), lags=1), fs=FS
            ),
            "NaN",
        ),
        (
            lambda: feature_matrix(
                {"a": np.ones(5)}, np.ones(5), FeatureSpec(("a",), lags=3), fs=FS
            ),
            "too short for 3 lags",
        ),
        (lambda: fit_miso([], FeatureSpec(("a",)), fs=FS), "no identification rides"),
        (
            lambda: fit_miso(
                [({"a": np.ones(50)}, np.ones(50), np.ones(40))], FeatureSpec(("a",), lags=1), fs=FS
            ),
            r"shape \(50,\)",
        ),
    ],
)
def test_bad_inputs(call, match):
    with pytest.raises(InputError, match=match):
        call()


@pytest.mark.parametrize("rows", [None, 37, 3])
def test_memory_light_apply_equals_the_full_lagged_product(rows, monkeypatch):
    """Also with row chunks shorter than the lags (each lag's terms cross chunk edges): the
    same numbers to rounding (the product's rounding may depend on the chunk's rows)."""
    x, v = _rides(n_rides=1, n=800, seed=9)[0]
    v = np.linspace(5.0, 25.0, 800)
    inv = fit_miso([(x, v, x["c1"] ** 2)], FeatureSpec(("c0", "c1", "c2"), lags=4), fs=FS)
    full = inv.apply_features(feature_matrix(x, v, inv.spec, fs=FS))
    one_chunk = inv.apply_channels(x, v, fs=FS)
    if rows is not None:
        monkeypatch.setattr(miso, "_ROWS", rows)
    got = inv.apply_channels(x, v, fs=FS)
    np.testing.assert_allclose(got, full, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(got, one_chunk, rtol=1e-13, atol=1e-12)
    # two inverses of one spec in one pass: each its own full lagged product
    other = fit_miso([(x, v, np.sin(x["c0"]))], inv.spec, fs=FS)
    both = miso.combine(miso.feature_blocks(x, v, inv.spec, fs=FS), [inv, other])
    np.testing.assert_allclose(both[0], full, rtol=1e-12, atol=1e-9)
    full_other = other.apply_features(feature_matrix(x, v, inv.spec, fs=FS))
    np.testing.assert_allclose(both[1], full_other, rtol=1e-12, atol=1e-9)
    with pytest.raises(InputError, match="share their feature spec"):
        miso.combine(miso.feature_blocks(x, v, inv.spec, fs=FS), [inv, _other_spec(inv)])
    monkeypatch.setattr(miso, "_WIDTH", 9)  # one inverse per pass (9 lags): the same numbers
    split = miso.combine(miso.feature_blocks(x, v, inv.spec, fs=FS), [inv, other])
    np.testing.assert_allclose(split[0], both[0], rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(split[1], both[1], rtol=1e-13, atol=1e-12)


def test_a_product_left_under_a_reused_id_is_not_taken() -> None:
    """The memo's key is an inverse's id: a product another inverse left under it (its id
    reused) is not taken as this inverse's."""
    from axlebox.process.tables import RideCache

    x, v = _rides(n_rides=1, n=400, seed=3)[0]
    spec = FeatureSpec(("c0", "c1", "c2"), lags=2)
    a = fit_miso([(x, v, x["c0"])], spec, fs=FS)
    b = fit_miso([(x, v, x["c2"])], spec, fs=FS)
    table = _table(x, v)
    cache = RideCache(table)
    cache.memo.put(("product", id(b)), (a, np.full(400, 1e9)))  # as if id(b) had been a's
    got = b.apply(table, cache)
    np.testing.assert_allclose(got, b.apply(table), rtol=1e-13)
    assert np.max(np.abs(got)) < 1e9


def _table(x, v):
    from types import MappingProxyType

    from axlebox.ingest import RideTable

    n = len(v)
    signals = {**x, "vehicle.speed": np.asarray(v, float)}
    return RideTable(
        np.arange(n, dtype=np.int64) * 6_666_667,
        np.cumsum(signals["vehicle.speed"]) / FS,
        MappingProxyType(signals),
        MappingProxyType({c: np.ones(n, bool) for c in signals}),
        MappingProxyType(dict.fromkeys(signals, "m/s^2")),
        FS,
        MappingProxyType({"ride_id": "ids"}),
    )


def _other_spec(inv):
    spec = miso.FeatureSpec(inv.spec.channels, kinds=inv.spec.kinds, lags=inv.spec.lags + 1)
    n = spec.n_features
    return MisoInverse(spec, np.ones(n), np.ones(n), 0.0, 0.0, "u")


def test_speed_scaling_is_clamped_to_the_identification_speeds():
    x, _ = _rides(n_rides=1, n=600, seed=2)[0]
    spec = FeatureSpec(("c0",), kinds=("vel_v",), lags=0, speed_range=(10.0, 20.0))
    at = {v: feature_matrix(x, np.full(600, v), spec, fs=FS) for v in (0.0, 5.0, 10.0, 40.0, 20.0)}
    np.testing.assert_array_equal(at[0.0], at[10.0])  # a stop scales like the slowest fitted ride
    np.testing.assert_array_equal(at[5.0], at[10.0])
    np.testing.assert_array_equal(at[40.0], at[20.0])
    np.testing.assert_allclose(at[10.0], 2 * at[20.0])
    again = FeatureSpec.from_dict(spec.to_dict())
    assert again.speed_range == (10.0, 20.0)


@pytest.mark.parametrize("per_call", [1, 3 * 700, 1 << 22])
def test_integrators_filter_a_few_columns_per_call_with_the_numbers_of_one_column_each(
    per_call, monkeypatch
):
    """The integrated features go through the zero-phase high-pass a few columns per call
    (short rides in one call); each column must be what filtering it alone gives, bit for bit,
    whatever the grouping (one column, groups of three with a short last one, all at once)."""
    import axlebox.process.miso as miso

    monkeypatch.setattr(miso, "_FILTER_SAMPLES", per_call)
    x = np.random.default_rng(4).standard_normal((700, 8))
    fs, hp = 150.0, 0.3
    sos = signal.butter(2, hp, "highpass", fs=fs, output="sos")
    pad = min(x.shape[0] - 1, 3 * int(fs / hp))
    alone = np.column_stack(
        [signal.sosfiltfilt(sos, np.cumsum(x[:, j]) / fs, padlen=pad) for j in range(8)]
    )
    got = miso._integrate(x, fs, hp)
    assert got.flags.c_contiguous
    np.testing.assert_array_equal(got, alone)

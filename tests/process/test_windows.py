"""A long ride reconstructed in windows gives the whole ride's numbers (issue 16, item 2): to
1e-9 of each reconstruction's spread, with a gap across a window's edge, for every method that
runs on windows (``miso``, ``fir``, ``narx`` and a blend of two) beside one that does not
(``siso``); without the integrators' settling context the same comparison fails."""

from __future__ import annotations

import dataclasses
from types import MappingProxyType

import numpy as np
import pytest

from axlebox.process import miso
from axlebox.process.blend import BlendInverse
from axlebox.process.fit import FitOptions, fit_targets
from axlebox.process.pipeline import load_rides
from axlebox.process.reconstruct import reconstruct_targets
from axlebox.process.reinstall import SensorTolerance
from axlebox.process.tables import RideCache
from axlebox.process.targets import Target
from axlebox.signals import recon_name, std_name
from axlebox.sim import simulate_fleet
from axlebox.vehicle import builtin_vehicle

FORCE, IRR = "ws1_left.force.z", "truth.ws1_left.irr.z"
WINDOW = 4000  # rows: the 3-minute ride (27 000 rows) is cut 6 times, inside its gaps too


def _with_gap(table, names, rows):
    valid = dict(table.valid)
    for n in names:
        v = valid[n].copy()
        v[rows] = False
        valid[n] = v
    return dataclasses.replace(table, valid=MappingProxyType(valid))


@pytest.fixture(scope="module")
def ride_and_targets(tmp_path_factory: pytest.TempPathFactory):
    base = tmp_path_factory.mktemp("windows")
    kw = {"vehicle": builtin_vehicle("y25"), "route_length_m": 8000.0, "speed_kmh": (50, 70)}
    train = load_rides(list(simulate_fleet(base / "fit", rides=3, seed=1, duration_s=8.0, **kw)))
    opts = FitOptions(
        methods=("miso", "fir", "narx", "siso"),
        lags=(3,),
        fir_lags=8,
        narx_lags=(3,),
        max_order=3,
        blend=False,
        sensor_tolerance=SensorTolerance(draws=1),
    )
    targets = []
    for method in opts.methods:
        res = fit_targets(train, [FORCE, IRR], options=dataclasses.replace(opts, methods=(method,)))
        targets += [dataclasses.replace(t, name=t.name) for t in res.targets if t.name == FORCE]
        if method == "narx":
            targets += [t for t in res.targets if t.name == IRR]
    by = {t.method: t for t in targets if t.name == FORCE}
    blend = BlendInverse(("narx", "fir"), (by["narx"].inverse, by["fir"].inverse), (0.75, 0.25))
    targets.append(Target(name=FORCE, method="blend", inverse=blend))
    (long,) = load_rides(list(simulate_fleet(base / "long", rides=1, seed=3, duration_s=180, **kw)))
    # a gap across the window edge at row 8000 in one axle box and the speed
    long = _with_gap(long, ["axlebox_fl.acc.z", "vehicle.speed"], slice(7950, 8060))
    return long, targets


def _compare(table, target, window_rows):
    """max |windowed − whole| / σ(whole) over the valid rows, and whether the masks agree."""
    whole = reconstruct_targets(table, [target])
    parts = reconstruct_targets(table, [target], window_rows=window_rows)
    name = recon_name(target.name)
    ok = whole.valid[name]
    same_mask = bool(np.array_equal(ok, parts.valid[name]))
    x, y = whole.signals[name][ok], parts.signals[name][ok]
    if std_name(target.name) in whole.signals:
        np.testing.assert_array_equal(
            whole.signals[std_name(target.name)], parts.signals[std_name(target.name)]
        )
    return float(np.max(np.abs(x - y)) / np.std(x)), same_mask


def test_a_window_edge_inside_a_gap_changes_nothing(ride_and_targets) -> None:
    table, targets = ride_and_targets
    assert len(table) > 5 * WINDOW
    assert sorted({t.method for t in targets}) == ["blend", "fir", "miso", "narx", "siso"]
    for target in targets:
        err, same_mask = _compare(table, target, WINDOW)
        assert same_mask, target.method
        assert err < 1e-9, (target.method, target.name, err)


def test_without_the_settling_context_the_windows_differ(ride_and_targets, monkeypatch) -> None:
    """The comparison can fail: context of the lags alone leaves the integrators' transients."""
    table, targets = ride_and_targets
    monkeypatch.setattr(miso, "SETTLE_PERIODS", 0.0)
    narx = next(t for t in targets if t.method == "narx" and t.name == FORCE)
    err, _ = _compare(table, narx, WINDOW)
    assert err > 1e-6


def test_windows_cover_every_row_once(ride_and_targets) -> None:
    table, _ = ride_and_targets
    cache = RideCache(table)
    seen = np.zeros(len(table), int)
    for w in cache.windows(WINDOW, 700):
        assert w.is_window and len(w.table) == w.rows.stop - w.rows.start
        assert w.own.stop - w.own.start <= WINDOW
        assert w.rows.start == max(w.rows.start + w.own.start - 700, 0)
        seen[w.rows.start + w.own.start : w.rows.start + w.own.stop] += 1
        x, _ = w.filled("axlebox_fl.acc.z")  # the ride's bridging, not the window's
        np.testing.assert_array_equal(x, cache.filled("axlebox_fl.acc.z")[0][w.rows])
    assert (seen == 1).all()


@pytest.mark.parametrize("seed", range(6))
def test_a_windows_bridged_signal_is_the_rides(seed: int) -> None:
    """A window bridges its gaps from the valid samples on either side of it, inside or outside
    the window, exactly as the whole ride does; the ride's own bridged array is never made."""
    from axlebox.ingest import RideTable

    rng = np.random.default_rng(seed)
    n = 3000
    ok = rng.random(n) > 0.02
    for _ in range(4):  # long gaps, some across a window's edge, some at the ride's ends
        a = int(rng.integers(0, n))
        ok[a : a + int(rng.integers(1, 700))] = False
    ok[: int(rng.integers(0, 3)) * 150] = False
    x = rng.normal(size=n)
    x[rng.integers(0, n, 5)] = np.nan  # not finite: bridged as well
    table = RideTable(
        time=np.arange(n, dtype=np.int64),
        distance=np.zeros(n),
        signals=MappingProxyType({"a": x}),
        valid=MappingProxyType({"a": ok}),
        units=MappingProxyType({"a": "m/s^2"}),
        rate_hz=150.0,
        meta=MappingProxyType({}),
    )
    whole_x, whole_ok = RideCache(table).filled("a")
    ride = RideCache(table)
    for w in ride.windows(int(rng.integers(200, 900)), int(rng.integers(0, 300))):
        wx, wok = w.filled("a")
        np.testing.assert_array_equal(wx, whole_x[w.rows])
        np.testing.assert_array_equal(wok, whole_ok[w.rows])
    assert not ride.memo.has(("filled", "a"))


def test_a_ride_s_arrays_are_freed_when_it_is_done_not_at_a_collection(ride_and_targets) -> None:
    """No reference cycle holds a reconstruction's caches: a cache that named itself as its
    own ride kept every feature block of a ride alive until the next garbage collection (in
    a batch worker, 250–560 MB of the last 1 h ride into the next one)."""
    import gc
    import weakref

    table, targets = ride_and_targets
    cache = RideCache(table)
    windows = [weakref.ref(w) for w in cache.windows(WINDOW, 700)]
    assert cache.ride is cache and not cache.is_window
    gone = weakref.ref(cache)
    del cache
    gc.disable()
    try:
        assert gone() is None and all(w() is None for w in windows)
        gc.collect()  # clear what other tests left, then count what a reconstruction leaves
        reconstruct_targets(table, targets, window_rows=WINDOW)
        assert gc.collect() == 0
    finally:
        gc.enable()


@pytest.mark.parametrize("window_rows", [WINDOW, 10**9])
def test_targets_that_share_a_spec_share_one_pass_and_their_numbers(
    ride_and_targets, window_rows, monkeypatch
) -> None:
    """Reconstructed together, the inverses of one feature spec (the narx members of the two
    targets and of the blend) go through their features in one pass, in windows or over the
    whole ride; each target's numbers are those it has alone, to rounding."""
    table, targets = ride_and_targets
    named = [dataclasses.replace(t, name=f"{t.name}.{t.method}") for t in targets]
    passes: list[int] = []
    real = miso.combine
    monkeypatch.setattr(miso, "combine", lambda b, inv: passes.append(len(inv)) or real(b, inv))
    together = reconstruct_targets(table, named, window_rows=window_rows)
    assert max(passes) == 2  # narx of the force and of the irregularity (the blend's is the same)
    for t in named:
        alone = reconstruct_targets(table, [t], window_rows=window_rows)
        name = recon_name(t.name)
        np.testing.assert_array_equal(together.valid[name], alone.valid[name])
        x, y = alone.signals[name], together.signals[name]
        np.testing.assert_allclose(y, x, rtol=0, atol=1e-12 * float(np.nanstd(x)))

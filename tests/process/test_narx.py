"""The ``narx`` features: relative axle-box–car-body motion in the simulator's conventions,
nonlinear regressors that recover a friction damper, and their place in the model file."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from axlebox.errors import ConfigError, InputError
from axlebox.process.fit import FitOptions
from axlebox.process.fit_multichannel import _candidates, _columns
from axlebox.process.fit_multichannel import narx_lacks as _narx_lacks
from axlebox.process.miso import (
    CORNER_FEATURES,
    FEATURES,
    FeatureSpec,
    MisoInverse,
    _highpass,
    corner_motion,
    corner_spec,
    feature_matrix,
    fit_miso,
    normal_equations,
)
from axlebox.process.modelfile import ModelFile, load_model, save_model
from axlebox.process.targets import Target
from axlebox.sim import ride as sim_ride
from axlebox.sim.dynamics import N_REC, REC
from axlebox.vehicle import builtin_vehicle

FS = 150.0
MID = slice(600, -600)  # away from the integrators' and high-pass's ends
BOXES = ("axlebox_fl", "axlebox_fr", "axlebox_rl", "axlebox_rr")
VEHICLE = builtin_vehicle("y25")
CHANNELS = tuple(
    [f"{b}.acc.{ax}" for b in BOXES for ax in "xyz"]
    + [f"frame.acc.{ax}" for ax in "xyz"]
    + [f"frame.gyro.{ax}" for ax in "xyz"]
)


def _sines(rng: np.random.Generator, t: np.ndarray, amp: float, k: int = 12):
    """A sum of sines (1-5 Hz) and its first two derivatives."""
    f = rng.uniform(1.0, 5.0, k)
    ph = rng.uniform(0, 2 * np.pi, k)
    a = amp * rng.uniform(0.3, 1.0, k) / np.sqrt(k)
    w = 2 * np.pi * f
    arg = np.outer(t, w) + ph
    return (
        np.sin(arg) @ a,
        np.cos(arg) @ (a * w),
        -np.sin(arg) @ (a * w * w),
    )


def _ride(seed: int, n: int = 4500):
    """Channels written by the simulator's own output stage (``sim.ride._channels``) from a known
    car-body and wheel-end motion, the speed, and the true relative velocity and displacement
    (wheel end − car-body point above it) per axle box."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / FS
    rec = np.zeros((n, N_REC))
    body = [_sines(rng, t, amp) for amp in (4e-3, 2e-3, 2e-3)]  # z_c, θ, φ
    wheels = [_sines(rng, t, 4e-3) for _ in range(4)]
    for k, (pos, vel, acc) in enumerate(body):
        rec[:, REC["CB_POS"].start + k] = pos
        rec[:, REC["CB_VEL"].start + k] = vel
        rec[:, REC["CB_ACC"].start + k] = acc
    for i, (_, _, acc) in enumerate(wheels):
        rec[:, REC["ZW_ACC"].start + i] = acc
    v = np.full(n, 20.0)
    out = sim_ride._channels(
        rec,
        np.zeros((n, 4)),
        np.zeros((n, 4)),
        np.zeros((n, 2)),
        v,
        np.zeros(n),
        20.0 * t,
        VEHICLE,
    )
    chans = {c: out[:, sim_ride._COL[c]] for c in CHANNELS}
    geo = VEHICLE.geometry
    a, b = geo.wheelbase / 2, geo.suspension_half_spacing
    xy = [(a, b), (a, -b), (-a, b), (-a, -b)]
    dv = np.column_stack(
        [
            wheels[i][1] - (body[0][1] - x * body[1][1] + y * body[2][1])
            for i, (x, y) in enumerate(xy)
        ]
    )
    dd = np.column_stack(
        [
            wheels[i][0] - (body[0][0] - x * body[1][0] + y * body[2][0])
            for i, (x, y) in enumerate(xy)
        ]
    )
    return chans, v, dv, dd


def _spec(**kw) -> FeatureSpec:
    return corner_spec(CHANNELS, VEHICLE, corners=BOXES, **kw)


def test_corner_motion_equals_the_true_relative_motion() -> None:
    chans, _, dv_true, dd_true = _ride(0)
    spec = _spec(kinds=("rel_vel", "rel_disp"), lags=0)
    x = np.column_stack([chans[c] for c in spec.channels])
    dv, dd = corner_motion(x - x.mean(axis=0), spec, fs=FS)
    # the closed form through the integrators' high-pass: once for Δv, twice for Δd (whose
    # error is the double integrator's start-up transient near the high-pass's corner)
    hp = lambda y: _highpass(y, FS, spec.highpass_hz)  # noqa: E731
    for got, true, tol in ((dv, hp(dv_true), 0.005), (dd, hp(hp(dd_true)), 0.03)):
        err = got[MID] - true[MID]
        assert np.sqrt(np.mean(err**2)) < tol * np.sqrt(np.mean(true[MID] ** 2))
    # the features are those columns at lag 0
    f = feature_matrix(chans, np.full(len(dv), 20.0), spec, fs=FS)
    np.testing.assert_allclose(f, np.hstack([dv, dd]))


def test_corner_geometry_comes_from_the_vehicle() -> None:
    spec = _spec(kinds=("rel_vel",))
    geo = VEHICLE.geometry
    assert spec.corner_x == (geo.wheelbase / 2,) * 2 + (-geo.wheelbase / 2,) * 2
    b = geo.suspension_half_spacing
    assert spec.corner_y == (b, -b, b, -b)
    assert spec.frame_x == geo.frame_sensor_x


def _friction_rides(n_rides: int = 4):
    """A Lenoir-like damper force from the true relative motion of the four corners."""
    mu_f, k, c, eps = 2000.0, 1.0e6, 1.0e3, 0.003
    rides = []
    for seed in range(n_rides):
        chans, v, dv, dd = _ride(10 + seed)
        u = (mu_f * np.tanh(dv / eps) + k * (dd - dd.mean(axis=0)) + c * dv)[:, 0] + 25_000.0
        rides.append((chans, v, u))
    return rides, mu_f, k


def _fit_inside(rides, spec: FeatureSpec) -> MisoInverse:
    """Ridge (small) on the rows away from the rides' ends, where the integrators have not
    settled (a motion that does not start at rest)."""
    ne = normal_equations(
        ((feature_matrix(ch, v, spec, fs=FS)[MID], {"u": u[MID]}) for ch, v, u in rides), spec
    )
    return ne.solve("u", 1e-9)


def test_narx_recovers_a_friction_damper_that_miso_cannot() -> None:
    rides, mu_f, k = _friction_rides()
    spec = _spec(kinds=("rel_vel", "rel_disp", "friction"), lags=0)
    narx = _fit_inside(rides[:3], spec)
    raw = narx.coef / narx.scale
    off = spec.offsets()
    # friction block: widths (0.001, 0.003, 0.01) × corners; the target is corner fl at 0.003
    friction = raw[off["friction"] : off["friction"] + spec.width("friction")].reshape(3, 4)
    assert friction[1, 0] == pytest.approx(mu_f, rel=0.01)
    assert np.abs(np.delete(friction.ravel(), 4)).max() < 0.01 * mu_f
    assert raw[off["rel_disp"]] == pytest.approx(k, rel=0.01)
    assert raw[off["rel_vel"]] == pytest.approx(1.0e3, rel=0.1)
    miso = _fit_inside(rides[:3], FeatureSpec(CHANNELS, lags=5))
    chans, v, u = rides[3]
    r_narx = np.corrcoef(narx.apply_channels(chans, v, fs=FS)[MID], u[MID])[0, 1]
    r_miso = np.corrcoef(miso.apply_channels(chans, v, fs=FS)[MID], u[MID])[0, 1]
    assert r_narx > 0.9999
    assert r_narx > r_miso + 0.005


def test_candidate_columns_are_the_candidates_feature_matrix() -> None:
    chans, v, _, _ = _ride(3, n=600)
    opts = FitOptions(narx_lags=(1, 2))
    widest, cands = _candidates("narx", CHANNELS, opts, (5.0, 25.0), VEHICLE)
    assert set(widest.kinds) == set(FEATURES) | set(CORNER_FEATURES)
    full = feature_matrix(chans, v, widest, fs=FS)
    assert full.shape[1] == widest.n_features
    for spec in cands:
        np.testing.assert_array_equal(
            full[:, _columns(widest, spec)], feature_matrix(chans, v, spec, fs=FS)
        )


def _narx_target() -> tuple[Target, dict, np.ndarray]:
    rides, _, _ = _friction_rides(2)
    spec = _spec(kinds=(*FEATURES, *CORNER_FEATURES), lags=2)
    inv = fit_miso(rides, spec, ridge=1e-6, fs=FS, target="ws1_left.force.z")
    target = Target(name="ws1_left.force.z", method="narx", inverse=inv, highpass_hz=0.3)
    return target, rides[1][0], rides[1][1]


def test_model_file_round_trips_a_narx_target(tmp_path: Path) -> None:
    target, chans, v = _narx_target()
    path = save_model(ModelFile((target,), FS, ("a",), (), ()), tmp_path / "m.json")
    (loaded,) = load_model(path).targets
    assert loaded.method == "narx"
    assert loaded.inverse.spec == target.inverse.spec
    np.testing.assert_array_equal(
        loaded.inverse.apply_channels(chans, v, fs=FS),
        target.inverse.apply_channels(chans, v, fs=FS),
    )


@pytest.mark.parametrize(
    ("change", "expect"),
    [
        ({"corner_x": [1e6, 1.0, -1.0, -1.0]}, "lever arms"),
        ({"corner_y": [1.0, -1.0]}, "one position per corner"),
        ({"frame_x": 1e300}, "lever arms"),
        ({"kinds": ["acc", "bogus"]}, "feature kinds"),
        ({"widths": [0.0]}, "widths"),
        ({"channels": list(CHANNELS[:12])}, "frame.acc.z"),
        ({"corners": []}, "one position per corner"),
    ],
)
def test_load_model_refuses_a_narx_spec_with_bad_geometry(
    tmp_path: Path, change: dict, expect: str
) -> None:
    target, _, _ = _narx_target()
    path = save_model(ModelFile((target,), FS, ("a",), (), ()), tmp_path / "m.json")
    d = json.loads(path.read_text())
    d["targets"][0]["inverse"]["spec"].update(change)
    path.write_text(json.dumps(d))
    with pytest.raises(ConfigError, match=expect) as err:
        load_model(path)
    assert "\n" not in str(err.value)


def test_load_model_refuses_a_non_finite_lever_arm(tmp_path: Path) -> None:
    target, _, _ = _narx_target()
    path = save_model(ModelFile((target,), FS, ("a",), (), ()), tmp_path / "m.json")
    text = path.read_text().replace('"frame_x": 0.9', '"frame_x": NaN', 1)
    assert "NaN" in text
    path.write_text(text)
    with pytest.raises(ConfigError):
        load_model(path)


def test_spec_checks_its_geometry() -> None:
    with pytest.raises(InputError, match="need the corners"):
        FeatureSpec(CHANNELS, kinds=("friction",))
    with pytest.raises(InputError, match="lever arms"):
        dataclasses.replace(_spec(kinds=("rel_vel",)), frame_x=float("nan"))
    with pytest.raises(InputError, match="_fl"):
        corner_spec(CHANNELS, VEHICLE, corners=("axlebox_xx",), kinds=("rel_vel",))


def test_default_channels_carry_narx() -> None:
    assert _narx_lacks(CHANNELS, FitOptions()) == []
    assert "frame.gyro.x" in _narx_lacks(CHANNELS[:-3], FitOptions())


def test_targets_sharing_a_ride_cache_get_what_each_computes_alone() -> None:
    """One RideCache for every target of a ride: shared blocks (same channels, high-pass,
    speed scaling) come from the cache, the rest is computed; each target's reconstruction
    equals its own from the raw arrays, bit for bit — a cache key that forgot what a block
    depends on (the high-pass, the speed scaling, the corners' kinds) would break this."""
    from types import MappingProxyType

    from axlebox.ingest import RideTable
    from axlebox.process.tables import RideCache, filled

    rng = np.random.default_rng(5)
    n = 3000
    signals = {c: rng.standard_normal(n).cumsum() * 0.01 for c in CHANNELS}
    signals["vehicle.speed"] = 20 + 5 * np.sin(np.arange(n) / 400)
    valid = {c: np.ones(n, bool) for c in signals}
    valid[CHANNELS[0]][1000:1040] = False  # a gap: bridged once, for every target
    table = RideTable(
        np.arange(n, dtype=np.int64) * 6_666_667,
        np.cumsum(signals["vehicle.speed"]) / FS,
        MappingProxyType(signals),
        MappingProxyType(valid),
        MappingProxyType(dict.fromkeys(signals, "m/s^2")),
        FS,
        MappingProxyType({"ride_id": "cache"}),
    )
    specs = [
        FeatureSpec(CHANNELS, lags=4),
        FeatureSpec(CHANNELS, lags=2, highpass_hz=0.5),  # another integrator: not shared
        FeatureSpec(CHANNELS, lags=3, speed_ref=10.0),  # another speed scaling
        _spec(kinds=("acc", "vel", "rel_vel", "friction"), lags=2),
        _spec(kinds=("vel_v", "rel_disp", "friction_disp", "stage", "creep"), lags=1),
        _spec(kinds=("acc", "friction"), lags=1, widths=(0.002,)),  # other friction widths
    ]
    cache = RideCache(table)
    chans = {c: filled(table, c)[0] for c in CHANNELS}
    for i, spec in enumerate(specs):
        coef = rng.standard_normal(spec.n_features)
        inv = MisoInverse(spec, coef, np.ones_like(coef), 1.5, 1e-3, f"t{i}")
        shared = inv.apply(table, cache)
        alone = inv.apply_channels(chans, signals["vehicle.speed"], fs=FS)
        np.testing.assert_array_equal(shared, alone)

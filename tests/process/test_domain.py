"""The identification domain and the uncertainty band: a ride of another load, vehicle or
speed is called outside (with the reason, a warning, and the rides dataset says so); a ride of
the fitted configuration is inside; the ±1.96 σ band holds 95 % of errors drawn like the
held-out ones."""

from __future__ import annotations

import re

import numpy as np
import pytest

from axlebox.errors import AxleboxWarning, InputError
from axlebox.process.fit import FitOptions, _Report, _uncertainty, fit_targets
from axlebox.process.miso import SPEED_MAX
from axlebox.process.modelfile import load_model, save_model
from axlebox.process.pipeline import load_rides
from axlebox.process.reconstruct import reconstruct_ride
from axlebox.signals import std_name
from axlebox.sim import simulate_fleet
from axlebox.vehicle import builtin_vehicle

TARGET = "ws1_left.force.z"


@pytest.fixture(scope="module")
def fitted(tmp_path_factory: pytest.TempPathFactory):
    base = tmp_path_factory.mktemp("domain")
    kw = {"duration_s": 6.0, "vehicle": builtin_vehicle("y25"), "route_length_m": 3000.0}
    train = load_rides(
        list(simulate_fleet(base / "fit", rides=3, seed=1, speed_kmh=(40, 60), **kw))
    )
    res = fit_targets(train, [TARGET], options=FitOptions(methods=("miso",), lags=(3,)))
    model = res
    save_model(model, base / "m.json")

    def rides(name: str, **more: object):
        args = {**kw, "seed": 5, "speed_kmh": (45, 55), "track_offset_m": 1500.0, **more}
        return load_rides(list(simulate_fleet(base / name, rides=1, **args)))[0]

    return load_model(base / "m.json"), rides


def test_the_domain_is_in_the_model_file(fitted) -> None:
    model, _ = fitted
    d = model.domain
    lo, hi = d["speed_mps"]
    assert 40 / 3.6 * 0.9 < lo < hi < 60 / 3.6 * 1.1
    assert d["wheel_load_n"] == pytest.approx(builtin_vehicle("y25").static_wheel_load)
    assert d["vehicle"]["suspension.friction_coefficient"] == pytest.approx(0.08)
    assert set(d["rms"]) >= {"axlebox_fl.acc.z", "frame.acc.z"}


def test_the_speed_scaling_holds_at_the_slowest_fitted_speed_only(fitted) -> None:
    """1/V is clamped at the slowest identification speed (stops), not at the fastest: a faster
    ride's creep features keep scaling (the domain check still calls that ride outside)."""
    model, _ = fitted
    spec = model.targets[0].inverse.spec
    lo, hi = model.domain["speed_mps"]
    assert spec.speed_range == (pytest.approx(lo, rel=0.01), SPEED_MAX)
    assert hi < 20.0 < SPEED_MAX


def test_a_force_keeps_the_high_pass_corner_that_scores_best(fitted) -> None:
    """Forces are fitted at each corner of ``force_highpass_hz`` and keep the one whose
    reported held-out score is best; the inverse's features use that corner."""
    model, _ = fitted
    (target,) = model.targets
    reported = {
        float(re.search(r"high-pass ([0-9.]+) Hz", c.description)[1]): c.pearson
        for c in model.candidates
        if c.method == "miso" and c.description.endswith("(as reported)")
    }
    assert set(reported) == set(FitOptions().force_highpass_hz) == {0.3, 0.2}
    assert len(set(reported.values())) == 2  # each corner reached the features
    best = max(reported, key=reported.__getitem__)
    assert target.highpass_hz == best == target.inverse.spec.highpass_hz
    assert target.validation["pearson"] == pytest.approx(reported[best])


def test_a_force_at_its_own_corner_has_that_corners_edge_zones(fitted) -> None:
    _, rides = fitted
    train = [rides(f"corner{i}") for i in range(3)]
    opts = FitOptions(methods=("miso",), lags=(3,), force_highpass_hz=(0.2,))
    (target,) = fit_targets(train, [TARGET], options=opts).targets
    assert target.highpass_hz == target.inverse.spec.highpass_hz == 0.2
    tau = np.sqrt(2) / (2 * np.pi * 0.2)  # the zero-phase high-pass's decay time at 0.2 Hz
    assert target.uncertainty["edge_s"][-1] == pytest.approx(4 * tau)
    with pytest.raises(InputError, match="Nyquist"):
        fit_targets(train, [TARGET], options=FitOptions(force_highpass_hz=(80.0,)))
    with pytest.raises(InputError, match="twice"):
        FitOptions(force_highpass_hz=(0.3, 0.3))


def test_a_ride_of_the_fitted_configuration_is_inside(fitted) -> None:
    model, rides = fitted
    out = reconstruct_ride(rides("same"), model)
    assert out.meta["reconstruction"]["domain"][TARGET] == {"inside": True, "reasons": []}
    std = out.signals[std_name(TARGET)][out.valid[std_name(TARGET)]]
    assert std.size and (std > 0).all()


@pytest.mark.parametrize(
    ("shift", "reason"),
    [
        ({"vehicle": builtin_vehicle("y25-loaded")}, "static wheel load"),
        (
            {
                "vehicle": builtin_vehicle("y25").updated(
                    {"suspension": {"friction_coefficient": 0.12}}
                )
            },
            "another vehicle: suspension.friction_coefficient 0.12 (fitted 0.08)",
        ),
        ({"speed_kmh": (110, 120)}, "outside the fitted"),
    ],
    ids=["loaded", "friction", "fast"],
)
def test_a_shifted_ride_is_outside_with_its_reason(fitted, shift, reason) -> None:
    model, rides = fitted
    ride = rides("shift", **shift)
    with pytest.warns(AxleboxWarning, match="outside the model's identification domain"):
        out = reconstruct_ride(ride, model)
    d = out.meta["reconstruction"]["domain"][TARGET]
    assert d["inside"] is False
    assert any(reason in r for r in d["reasons"]), d["reasons"]


def test_the_rides_dataset_says_whether_a_ride_was_inside(fitted) -> None:
    from axlebox.export.rides import ride_row

    model, rides = fitted
    with pytest.warns(AxleboxWarning):
        out = reconstruct_ride(rides("loaded", vehicle=builtin_vehicle("y25-loaded")), model)
    row = ride_row(out).to_pylist()[0]
    assert row["domain_inside"] is False
    assert row["domain_reasons"][0].startswith(f"{TARGET}: static wheel load")
    row = ride_row(reconstruct_ride(rides("same"), model)).to_pylist()[0]
    assert row["domain_inside"] is True and row["domain_reasons"] == []


def test_the_band_holds_95_percent_of_errors_like_the_held_out_ones() -> None:
    """Errors σ(v) = 1 + 0.1·v, heavier-tailed than Gaussian (Student t, 5 dof): the calibrated
    band must hold 95 % of fresh errors at any speed, not the Gaussian 1.96 σ's share."""
    rng = np.random.default_rng(0)
    speeds = np.array([10.0, 15.0, 20.0, 25.0, 30.0])

    def errors(v: float, n: int) -> np.ndarray:
        return (1 + 0.1 * v) * rng.standard_t(5, n) / np.sqrt(5 / 3)

    rep = _Report((0.9,) * 5, tuple(speeds), tuple(errors(v, 4000) for v in speeds))
    u = _uncertainty(rep)
    for v in (12.0, 28.0):
        sigma = u["a"] + u["b"] * v
        fresh = errors(v, 20_000)
        assert np.mean(np.abs(fresh) <= 1.96 * sigma) == pytest.approx(0.95, abs=0.01)
    assert u["b"] > 0  # speed-dependent


def _strip(table, *names):
    import dataclasses
    from types import MappingProxyType

    keep = [n for n in table.signals if n not in names]
    return dataclasses.replace(
        table,
        signals=MappingProxyType({n: table.signals[n] for n in keep}),
        valid=MappingProxyType({n: table.valid[n] for n in keep}),
        units=MappingProxyType({n: table.units[n] for n in keep}),
    )


@pytest.fixture(scope="module")
def plain_rides(tmp_path_factory: pytest.TempPathFactory):
    base = tmp_path_factory.mktemp("plain")
    return load_rides(list(simulate_fleet(base, rides=3, seed=2, duration_s=5.0)))


def test_rides_without_a_speed_signal_still_fit(plain_rides) -> None:
    """fir needs no speed: folds, scores and σ fall back to what is known (a constant σ)."""
    rides = [_strip(t, "vehicle.speed") for t in plain_rides]
    res = fit_targets(rides, [TARGET], options=FitOptions(methods=("fir",), fir_lags=10))
    (target,) = res.targets
    assert np.isfinite(target.validation["pearson"])
    assert target.uncertainty["b"] == 0.0


def test_a_ride_that_scores_nothing_does_not_stop_the_fit(plain_rides) -> None:
    """One ride whose accelerometer is never valid over a whole window: no score from it."""
    import dataclasses
    from types import MappingProxyType

    bad = plain_rides[0]
    valid = dict(bad.valid)
    valid["axlebox_fl.acc.z"] = np.arange(len(bad)) % 7 != 0  # a gap every 7 samples
    rides = [dataclasses.replace(bad, valid=MappingProxyType(valid)), *plain_rides[1:]]
    res = fit_targets(rides, [TARGET], options=FitOptions(methods=("miso",), lags=(5,)))
    (target,) = res.targets
    assert np.isfinite(target.validation["pearson"])
    assert len(target.validation["pearson_folds"]) == 2  # the unscorable ride's fold left out


def test_a_model_file_without_a_domain_says_nothing_about_it(fitted, tmp_path) -> None:
    import json

    model, rides = fitted
    d = json.loads(json.dumps(model.to_dict()))
    del d["domain"]
    (tmp_path / "old.json").write_text(json.dumps(d))
    old = load_model(tmp_path / "old.json")
    assert old.domain == {}
    out = reconstruct_ride(rides("old-file", vehicle=builtin_vehicle("y25-loaded")), old)
    assert out.meta["reconstruction"]["domain"] == {}


def test_a_fit_on_two_load_states_calls_rides_of_either_inside(fitted, tmp_path) -> None:
    """Identified on an empty and a loaded wagon: each build is in the domain (not the mean of
    their loads, which would be neither), a third build is outside with its own reasons."""
    _, rides = fitted
    kw = {"duration_s": 6.0, "route_length_m": 3000.0, "speed_kmh": (40, 60)}
    train = [
        t
        for name, vehicle in (("empty", "y25"), ("loaded", "y25-loaded"))
        for t in load_rides(
            list(
                simulate_fleet(
                    tmp_path / name, rides=2, seed=1, vehicle=builtin_vehicle(vehicle), **kw
                )
            )
        )
    ]
    res = fit_targets(train, [TARGET], options=FitOptions(methods=("miso",), lags=(3,)))
    save_model(res, tmp_path / "m.json")
    model = load_model(tmp_path / "m.json")
    loads = sorted(b["wheel_load_n"] for b in model.domain["builds"])
    expected = sorted(builtin_vehicle(v).static_wheel_load for v in ("y25", "y25-loaded"))
    assert loads == pytest.approx(expected)
    assert model.domain["wheel_load_n"] is None and model.domain["vehicle"] is None
    for vehicle in ("y25", "y25-loaded"):
        out = reconstruct_ride(rides(f"mixed-{vehicle}", vehicle=builtin_vehicle(vehicle)), model)
        d = out.meta["reconstruction"]["domain"][TARGET]
        assert d["inside"], d["reasons"]
    other = builtin_vehicle("y25").updated({"suspension": {"friction_coefficient": 0.12}})
    with pytest.warns(AxleboxWarning, match="outside the model's identification domain"):
        out = reconstruct_ride(rides("mixed-other", vehicle=other), model)
    d = out.meta["reconstruction"]["domain"][TARGET]
    assert d["reasons"] == [
        "another vehicle: suspension.friction_coefficient 0.12 (fitted 0.08)"
    ], d["reasons"]


def test_a_malformed_build_is_refused(fitted, tmp_path) -> None:
    import json

    from axlebox.errors import ConfigError

    model, _ = fitted
    d = json.loads(json.dumps(model.to_dict()))
    assert len(d["domain"]["builds"]) == 1
    d["domain"]["builds"][0]["wheel_load_n"] = -1.0
    (tmp_path / "bad.json").write_text(json.dumps(d))
    with pytest.raises(ConfigError, match=r"domain.builds\[0\].wheel_load_n must be a positive"):
        load_model(tmp_path / "bad.json")

"""Held-out rides read through re-installed sensors: what the transform does to a ride (closed
forms: a pure rotation keeps every vector's length and the angle between the frame's
acceleration and its rotation rate; a pure scale error is a constant ratio per axis), what it
leaves alone, and how it feeds the band."""

from __future__ import annotations

import dataclasses
from types import MappingProxyType

import numpy as np
import pytest
from click.testing import CliRunner

from axlebox.cli import cli
from axlebox.errors import ConfigError, InputError
from axlebox.ingest import RideTable
from axlebox.process.fit import FitOptions, fit_targets
from axlebox.process.modelfile import _uncertainty as checked_uncertainty
from axlebox.process.pipeline import load_rides
from axlebox.process.reinstall import SensorTolerance, reinstalled
from axlebox.process.targets import Target
from axlebox.sim import simulate_fleet
from axlebox.vehicle import builtin_vehicle

PLACES = ("axlebox_fl", "frame")


def _table(n: int = 400, seed: int = 0) -> RideTable:
    rng = np.random.default_rng(seed)
    names = [f"{p}.acc.{a}" for p in PLACES for a in "xyz"] + [f"frame.gyro.{a}" for a in "xyz"]
    names += ["truth.axlebox_fl.acc.z", "ws1_left.force.z"]
    signals = {k: rng.standard_normal(n) + (9.81 if k.endswith("acc.z") else 0.0) for k in names}
    valid = {k: np.ones(n, bool) for k in names}
    valid["axlebox_fl.acc.y"][50:60] = False
    signals["axlebox_fl.acc.y"][50:60] = np.nan
    return RideTable(
        time=np.arange(n, dtype=np.int64) * 6_666_667,
        distance=np.arange(n, dtype=np.float64),
        signals=MappingProxyType(signals),
        valid=MappingProxyType(valid),
        units=MappingProxyType(dict.fromkeys(names, "")),
        rate_hz=150.0,
        meta=MappingProxyType({}),
    )


def _triple(t: RideTable, place: str, q: str = "acc") -> np.ndarray:
    return np.stack([t.signals[f"{place}.{q}.{a}"] for a in "xyz"], axis=1)


def test_a_pure_misalignment_is_a_rotation_shared_by_the_frame_gyro() -> None:
    t = _table()
    r = reinstalled(t, SensorTolerance(0.0, 0.0, 0.05), np.random.default_rng(3))
    ok = np.ones(len(t), bool)
    ok[50:60] = False
    for place in PLACES:
        x, y = _triple(t, place)[ok], _triple(r, place)[ok]
        assert np.abs(y - x).max() > 0.05  # it moved …
        np.testing.assert_allclose(np.linalg.norm(y, axis=1), np.linalg.norm(x, axis=1), rtol=1e-12)
    dots = [np.sum(_triple(s, "frame") * _triple(s, "frame", "gyro"), axis=1) for s in (t, r)]
    np.testing.assert_allclose(dots[1], dots[0], rtol=1e-9, atol=1e-12)


def test_a_pure_scale_error_is_one_ratio_per_axis() -> None:
    t = _table()
    r = reinstalled(t, SensorTolerance(0.05, 0.0, 0.0), np.random.default_rng(4))
    ratios = []
    for place in PLACES:
        q = _triple(r, place)[60:] / _triple(t, place)[60:]
        np.testing.assert_allclose(q, np.broadcast_to(q[0], q.shape), rtol=1e-12)
        ratios.extend(q[0])
    assert 0.0 < np.std(np.asarray(ratios) - 1.0) < 0.2  # drawn around 1 at 5 %
    np.testing.assert_array_equal(_triple(r, "frame", "gyro"), _triple(t, "frame", "gyro"))


def test_invalid_samples_truth_forces_and_validity_are_left_alone() -> None:
    t = _table()
    r = reinstalled(t, SensorTolerance(0.05, 0.05, 0.05), np.random.default_rng(5))
    for k in t.signals:
        np.testing.assert_array_equal(r.valid[k], t.valid[k])
    for k in ("truth.axlebox_fl.acc.z", "ws1_left.force.z"):
        np.testing.assert_array_equal(r.signals[k], t.signals[k])
    # a row with one axis invalid cannot be rotated: the other two axes keep their values
    np.testing.assert_array_equal(
        _triple(r, "axlebox_fl")[50:60, ::2], _triple(t, "axlebox_fl")[50:60, ::2]
    )
    assert np.isnan(r.signals["axlebox_fl.acc.y"][50:60]).all()


def test_one_seed_is_one_installation() -> None:
    t, tol = _table(), SensorTolerance()
    a, b, c = (reinstalled(t, tol, np.random.default_rng(s)) for s in (7, 7, 8))
    np.testing.assert_array_equal(_triple(a, "frame"), _triple(b, "frame"))
    assert not np.array_equal(_triple(a, "frame"), _triple(c, "frame"))


@pytest.mark.parametrize(
    "kw", [{"scale": -0.01}, {"cross_axis": 0.5}, {"misalignment": float("nan")}, {"draws": 0}]
)
def test_the_tolerance_is_checked(kw: dict[str, float]) -> None:
    with pytest.raises(InputError):
        SensorTolerance(**kw)  # type: ignore[arg-type]


def test_fit_refuses_a_malformed_tolerance_in_one_line(tmp_path) -> None:
    res = CliRunner().invoke(
        cli,
        [
            "fit",
            str(tmp_path / "r.parquet"),
            "--input",
            "ws1_left.force.z",
            "--out",
            str(tmp_path / "m.json"),
            "--sensor-tolerance",
            "0.02,0.01",
        ],
    )
    assert res.exit_code == 2
    assert "--sensor-tolerance" in res.output and "three numbers" in res.output
    assert "Traceback" not in res.output


@pytest.fixture(scope="module")
def rides(tmp_path_factory: pytest.TempPathFactory):
    base = tmp_path_factory.mktemp("reinstall")
    kw = {"duration_s": 6.0, "vehicle": builtin_vehicle("y25"), "route_length_m": 3000.0}
    return load_rides(list(simulate_fleet(base, rides=3, seed=1, speed_kmh=(40, 60), **kw)))


def _band(rides, tolerance: SensorTolerance) -> dict:
    opts = FitOptions(methods=("miso",), lags=(3,), sensor_tolerance=tolerance)
    return dict(fit_targets(rides, ["truth.ws1_left.irr.z"], options=opts).targets[0].uncertainty)


def test_the_band_widens_for_re_installed_sensors_and_records_the_tolerance(rides) -> None:
    off = _band(rides, SensorTolerance(0.0, 0.0, 0.0))
    tiny = _band(rides, SensorTolerance(1e-9, 1e-9, 1e-9, draws=1))
    wide = _band(rides, SensorTolerance(0.05, 0.03, 0.03))
    assert off["sensor_tolerance"] == {
        "scale": 0.0,
        "cross_axis": 0.0,
        "misalignment_rad": 0.0,
        "draws": 4,
    }
    # the re-installed path reads the same rides: a vanishing tolerance gives the same band
    for k in ("a", "b", "calibration"):
        assert tiny[k] == pytest.approx(off[k], rel=1e-6, abs=1e-15)
    np.testing.assert_allclose(tiny["rides_rms"], off["rides_rms"], rtol=1e-6)
    # every held-out ride errs more through other sensors than through its own
    assert all(w > o for w, o in zip(wide["rides_rms"], off["rides_rms"], strict=True))
    assert wide["a"] + wide["b"] * 15.0 > off["a"] + off["b"] * 15.0


def test_the_identification_vehicle_keeps_the_band_of_its_own_sensors(rides) -> None:
    off = _band(rides, SensorTolerance(0.0, 0.0, 0.0))
    wide = _band(rides, SensorTolerance(0.05, 0.03, 0.03))
    own = wide["own_installation"]
    assert own["vehicles"] == sorted({t.vehicle for t in rides})
    for k in ("a", "b", "calibration", "edge_factor"):  # the held-out rides as recorded
        assert own[k] == pytest.approx(off[k], rel=1e-12)
    assert "own_installation" not in off


def _ride_of(vehicle: str | None) -> RideTable:
    t = _table(n=300)
    return dataclasses.replace(t, meta=MappingProxyType({"vehicle": vehicle} if vehicle else {}))


def test_std_picks_the_band_by_the_ride_s_vehicle() -> None:
    base = {"a": 2.0, "b": 0.0, "speed_range_mps": [10.0, 20.0]}
    unc = base | {
        "own_installation": {
            "a": 1.0,
            "b": 0.0,
            "speed_range_mps": [10.0, 20.0],
            "vehicles": ["wagon-7"],
        }
    }
    target = Target("x", "miso", None, uncertainty=unc)  # type: ignore[arg-type]
    assert np.all(target.std(_ride_of("wagon-7")) == 1.0)
    for other in ("wagon-8", None):
        assert np.all(target.std(_ride_of(other)) == 2.0)
    older = Target("x", "miso", None, uncertainty=base)  # type: ignore[arg-type]
    assert np.all(older.std(_ride_of("wagon-7")) == 2.0)


@pytest.mark.parametrize(
    "own",
    [
        {"a": 1.0, "b": 0.0, "speed_range_mps": [1.0, 2.0]},
        {"a": 1.0, "b": 0.0, "speed_range_mps": [1.0, 2.0], "vehicles": []},
        {"a": -1.0, "b": 0.0, "speed_range_mps": [1.0, 2.0], "vehicles": ["w"]},
        "wagon",
    ],
)
def test_the_model_file_checks_the_own_installation_band(own, tmp_path) -> None:
    good = {"a": 2.0, "b": 0.0, "speed_range_mps": [1.0, 2.0]}
    with pytest.raises(ConfigError, match="uncertainty of target 'x'"):
        checked_uncertainty(good | {"own_installation": own}, tmp_path, "x")

"""The ±1.96 σ band near the ends of a valid run: errors there are larger (the integrators'
and the high-passed reference's start-up transients), so the calibration widens the band in
edge zones, and its coverage no longer depends on how long the rides are."""

from __future__ import annotations

import json
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy import stats

from axlebox.errors import ConfigError
from axlebox.ingest import RideTable
from axlebox.process.fit import _edge_zones, _Report, _uncertainty
from axlebox.process.modelfile import _uncertainty as checked_uncertainty
from axlebox.process.tables import edge_distance
from axlebox.process.targets import Target

FloatArray = NDArray[np.float64]

FS = 150.0
HP = 0.3
TAU = np.sqrt(2) / (2 * np.pi * HP)  # the high-pass's decay time, 0.75 s


def _ride_errors(
    rng: np.random.Generator, v: float, seconds: float, edge_gain: float
) -> tuple[FloatArray, FloatArray]:
    """Errors of one ride, Student t (5 dof) of scale (1 + 0.1 v)(1 + edge_gain·e^(−d/τ)),
    with their distances d in seconds to the nearer end."""
    d = edge_distance(np.ones(int(seconds * FS), bool)) / FS
    scale = (1 + 0.1 * v) * (1 + edge_gain * np.exp(-d / TAU))
    return scale * rng.standard_t(5, d.size) / np.sqrt(5 / 3), d


def _held_out(rng: np.random.Generator, edge_gain: float, seconds: float = 20.0) -> _Report:
    speeds = (10.0, 15.0, 20.0, 25.0, 30.0)
    rides = [_ride_errors(rng, v, seconds, edge_gain) for v in speeds]
    return _Report((0.9,) * 5, speeds, tuple(e for e, _ in rides), tuple(d for _, d in rides))


def _sigma(u: dict[str, Any], v: float, d: FloatArray) -> FloatArray:
    g = np.append(u.get("edge_factor", []), 1.0)
    zone = np.searchsorted(np.asarray(u.get("edge_s", [])), d, side="right")
    return (u["a"] + u["b"] * v) * g[zone]


def test_gaussian_errors_without_edges_give_their_own_sigma_back() -> None:
    """Closed form: errors N(0, σ²) with σ = 2 + 0.05 v everywhere — the band is ±1.96 σ
    itself (a, b within a few per cent), and no zone is widened by more than the noise."""
    rng = np.random.default_rng(1)
    speeds = (10.0, 15.0, 20.0, 25.0, 30.0)
    n = int(20 * FS)
    d = edge_distance(np.ones(n, bool)) / FS
    errors = tuple((2 + 0.05 * v) * rng.standard_normal(n) for v in speeds)
    u = _uncertainty(_Report((0.9,) * 5, speeds, errors, (d,) * 5), highpass_hz=HP)
    assert u["a"] == pytest.approx(2.0, rel=0.05)
    assert u["b"] == pytest.approx(0.05, rel=0.15)
    assert u["edge_s"] == pytest.approx([0.5 * TAU, TAU, 2 * TAU, 4 * TAU])
    assert max(u["edge_factor"]) < 1.15


@pytest.mark.parametrize("seconds", [10.0, 60.0])
def test_the_band_holds_95_percent_on_rides_of_any_length(seconds: float) -> None:
    """Errors five times larger at a ride's ends, decaying with the high-pass's τ: calibrated
    on 20 s rides, the band holds 95 % of a fresh 10 s or 60 s ride's errors — at its ends
    and inside alike. One width for the whole ride (the calibration before the edge zones)
    holds a length-dependent share, near 100 % inside and far less at the ends."""
    rng = np.random.default_rng(0)
    rep = _held_out(rng, edge_gain=4.0)
    new, old = _uncertainty(rep, highpass_hz=HP), _uncertainty(rep)
    assert "edge_s" not in old and new["edge_factor"][0] > 3
    for v in (12.0, 28.0):
        fresh = [_ride_errors(rng, v, seconds, 4.0) for _ in range(20)]
        e, d = np.concatenate([x for x, _ in fresh]), np.concatenate([y for _, y in fresh])
        inside = np.abs(e) <= 1.96 * _sigma(new, v, d)
        edge = d < TAU
        assert inside.mean() == pytest.approx(0.95, abs=0.01)
        assert inside[edge].mean() == pytest.approx(0.95, abs=0.03)
        assert inside[d > 4 * TAU].mean() == pytest.approx(0.95, abs=0.015)
        one_width = np.abs(e) <= 1.96 * _sigma(old, v, d)
        assert one_width[d > 4 * TAU].mean() > 0.97
        assert one_width[edge].mean() < 0.85


def test_the_interior_band_matches_the_closed_form_quantile() -> None:
    """Away from the ends the errors are t(5)·(1 + 0.1 v)/√(5/3): 1.96 σ must be their
    exact 95 % two-sided quantile, t₅(0.975)·(1 + 0.1 v)/√(5/3), within 3 %."""
    rng = np.random.default_rng(2)
    u = _uncertainty(_held_out(rng, edge_gain=4.0, seconds=40.0), highpass_hz=HP)
    for v in (12.0, 20.0, 28.0):
        exact = stats.t.ppf(0.975, 5) * (1 + 0.1 * v) / np.sqrt(5 / 3)
        assert 1.96 * (u["a"] + u["b"] * v) == pytest.approx(exact, rel=0.03)


def test_rides_shorter_than_the_edge_zones_still_calibrate() -> None:
    """6 s rides have no interior beyond 4 τ: the innermost zone is the reference, σ(v) is
    fitted to whole rides, and the band still holds 95 % of the held-out errors."""
    rng = np.random.default_rng(3)
    rep = _held_out(rng, edge_gain=4.0, seconds=6.0)
    u = _uncertainty(rep, highpass_hz=HP)
    assert "rides_rms_interior" not in u and len(u["edge_factor"]) == 4
    inside = [
        np.abs(e) <= 1.96 * _sigma(u, v, d)
        for e, v, d in zip(rep.errors, rep.speeds, rep.edges, strict=True)
    ]
    assert np.concatenate(inside).mean() == pytest.approx(0.95, abs=0.002)


def _table(n: int, speed: float = 20.0) -> RideTable:
    return RideTable(
        np.arange(n, dtype=np.int64) * 6_666_667,
        np.arange(n) * speed / FS,
        MappingProxyType({"vehicle.speed": np.full(n, speed)}),
        MappingProxyType({"vehicle.speed": np.ones(n, bool)}),
        MappingProxyType({"vehicle.speed": "m/s"}),
        FS,
        MappingProxyType({"ride_id": "t"}),
    )


def test_target_std_widens_at_the_ends_of_each_valid_run_only_with_edge_zones() -> None:
    base = {"model": "a + b*speed", "a": 1.0, "b": 0.1, "speed_range_mps": [10.0, 30.0]}
    zones = {"edge_s": [0.5, 1.0], "edge_factor": [3.0, 2.0]}
    table = _table(1500)
    old = Target("x", "miso", None, uncertainty=base).std(table)  # type: ignore[arg-type]
    np.testing.assert_array_equal(old, np.full(1500, 3.0))  # a file before the zones
    target = Target("x", "miso", None, uncertainty=base | zones)  # type: ignore[arg-type]
    valid = np.ones(1500, bool)
    valid[700:750] = False  # a gap: two runs
    s = target.std(table, valid=valid)
    assert s is not None
    # sample k of a run lies k + 1 samples from its end: < 0.5 s up to 74 samples
    assert s[0] == s[73] == s[699] == s[750] == s[1426] == 9.0  # under 0.5 s from an end: × 3
    assert s[74] == s[148] == s[625] == 6.0  # 0.5–1 s: × 2
    assert s[149] == s[400] == s[1349] == 3.0  # inside: × 1
    whole = target.std(table)  # default: one run, the ride
    assert whole is not None and s[1499] == whole[1499] == 9.0 and whole[700] == 3.0


@pytest.mark.parametrize(
    "bad",
    [
        {"edge_s": [1.0, 0.5], "edge_factor": [2.0, 1.5]},
        {"edge_s": [0.5, 1.0], "edge_factor": [2.0]},
        {"edge_s": [0.5], "edge_factor": [-1.0]},
        {"edge_s": [0.5], "edge_factor": ["x"]},
        {"edge_factor": [2.0]},
    ],
)
def test_the_model_file_checks_the_edge_zones(bad: dict[str, Any], tmp_path: Path) -> None:
    good = {"model": "a + b*speed", "a": 1.0, "b": 0.1, "speed_range_mps": [10.0, 30.0]}
    assert checked_uncertainty(good, tmp_path, "x") == good  # older files: no zones, read
    with pytest.raises(ConfigError, match="edge"):
        checked_uncertainty(json.loads(json.dumps(good | bad)), tmp_path, "x")


def test_edge_zones_follow_the_high_pass() -> None:
    assert _edge_zones(0.3) == pytest.approx([0.375, 0.75, 1.5, 3.0], rel=1e-3)
    assert _edge_zones(0.6)[-1] == pytest.approx(_edge_zones(0.3)[-1] / 2)

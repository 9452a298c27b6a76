"""The blend of two methods' inverses: its reconstruction is the weighted mean of its
members' (closed form), it survives the model file, malformed blends are refused, and the fit
keeps a blend only where its reported score beats every single method's."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from axlebox.errors import ConfigError, InputError
from axlebox.ingest import read_ride_table
from axlebox.process.blend import BlendInverse
from axlebox.process.fit import FitOptions, fit_targets
from axlebox.process.methods import read_inverse
from axlebox.process.modelfile import load_model, save_model
from axlebox.process.pipeline import load_rides
from axlebox.process.reconstruct import reconstruct_ride
from axlebox.process.tables import RideCache
from axlebox.signals import recon_name


@pytest.fixture(scope="module")
def members(demo_fleet):
    model = load_model(demo_fleet.model)
    table = read_ride_table(demo_fleet.tables[0])
    a, b = model.targets[0], model.targets[1]
    return model, table, a, b


def test_a_blend_is_the_weighted_mean_of_its_members(members) -> None:
    _, table, a, b = members
    blend = BlendInverse((a.method, b.method), (a.inverse, b.inverse), (0.3, 0.7))
    want = 0.3 * a.inverse.apply(table) + 0.7 * b.inverse.apply(table)
    np.testing.assert_allclose(blend.apply(table, RideCache(table)), want, rtol=1e-12, atol=1e-9)
    assert blend.reach == max(a.inverse.reach, b.inverse.reach)
    assert set(blend.needs) == set(a.inverse.needs) | set(b.inverse.needs)
    again = read_inverse("blend", json.loads(json.dumps(blend.to_dict())))
    np.testing.assert_array_equal(again.apply(table), blend.apply(table))
    assert "0.3 × " in blend.describe() and " + 0.7 × " in blend.describe()


@pytest.mark.parametrize(
    ("weights", "methods"),
    [
        ((0.5, 0.6), ("miso", "miso")),
        ((1.2, -0.2), ("miso", "miso")),
        ((1.0,), ("miso",)),
        ((0.5, 0.5), ("miso", "blend")),
    ],
)
def test_malformed_blends_are_refused(members, weights, methods) -> None:
    _, _, a, b = members
    inv = (a.inverse, b.inverse)[: len(methods)]
    with pytest.raises(InputError):
        BlendInverse(methods, inv, weights)


def test_a_blend_target_survives_the_model_file_and_a_bad_one_is_refused(members, tmp_path) -> None:
    model, table, a, b = members
    blend = dataclasses.replace(
        a,
        method="blend",
        inverse=BlendInverse(("miso", "miso"), (a.inverse, b.inverse), (0.6, 0.4)),
    )
    path = save_model(
        dataclasses.replace(model, targets=(blend, *model.targets[1:])), tmp_path / "m.json"
    )
    got = reconstruct_ride(table, load_model(path))
    want = 0.6 * a.inverse.apply(table) + 0.4 * b.inverse.apply(table)
    ok = got.valid[recon_name(a.name)]
    np.testing.assert_allclose(got.signals[recon_name(a.name)][ok], want[ok], rtol=1e-12, atol=1e-9)
    d = json.loads(path.read_text())
    d["targets"][0]["inverse"]["members"][1]["weight"] = 0.5  # sums to 1.1
    path.write_text(json.dumps(d))
    with pytest.raises(ConfigError, match=r"m\.json.*positive weights summing to 1"):
        load_model(path)
    d["targets"][0]["inverse"]["members"][1] |= {"weight": 0.4, "method": "magic"}
    path.write_text(json.dumps(d))
    with pytest.raises(ConfigError, match="unknown method 'magic'"):
        load_model(path)


def test_the_fit_keeps_the_best_reported_score_blends_included(demo_fleet) -> None:
    rides = load_rides(list(demo_fleet.rides[:4]))
    target = "ws1_left.force.y"
    opts = FitOptions(methods=("miso", "fir"), lags=(3,), fir_lags=10)
    model = fit_targets(rides, [target], options=opts)
    log = [
        c for c in model.candidates if c.target == target and c.description.startswith("selected")
    ]
    assert {c.method for c in log} == {"miso", "fir", "blend"}
    assert sum(c.method == "blend" for c in log) == 2  # one pair, two weights tried
    best = max(log, key=lambda c: c.pearson)
    (kept,) = model.targets
    assert kept.method == best.method and kept.validation["pearson"] == pytest.approx(best.pearson)
    off = fit_targets(rides, [target], options=dataclasses.replace(opts, blend=False))
    assert "blend" not in {c.method for c in off.candidates}
    assert off.targets[0].method in {"miso", "fir"}

"""What the reviewer found: dead sensors, strict JSON, SISO static load, bad seeds."""

import dataclasses
import json
import warnings
from types import MappingProxyType

import numpy as np
import pytest
from click.testing import CliRunner

from axlebox.cli import cli
from axlebox.errors import AxleboxWarning
from axlebox.ingest import read_ride_table
from axlebox.process.fit import FitOptions, fit_targets
from axlebox.process.fitbase import Candidate
from axlebox.process.measured import with_measured_forces
from axlebox.process.modelfile import ModelFile, load_model, save_model
from axlebox.process.reconstruct import reconstruct_ride, score_ride
from axlebox.vehicle import G


@pytest.fixture(scope="module")
def tables(demo_fleet):
    demo = demo_fleet
    return [with_measured_forces(read_ride_table(p)) for p in demo.tables], demo


def _dead(table, name):
    signals = dict(table.signals)
    valid = dict(table.valid)
    signals[name] = np.full(len(table), np.nan)
    valid[name] = np.zeros(len(table), bool)
    return dataclasses.replace(
        table, signals=MappingProxyType(signals), valid=MappingProxyType(valid)
    )


def test_a_dead_accelerometer_gives_a_null_reconstruction_not_an_abort(tables):
    tabs, demo = tables
    model = load_model(demo.model)
    ride = _dead(tabs[-1], "axlebox_fl.acc.z")
    with pytest.warns(AxleboxWarning, match="axlebox_fl.acc.z has no valid sample"):
        out = reconstruct_ride(ride, model)
    assert not out.valid["recon.ws1_left.force.z"].any()
    assert {s.target for s in score_ride(out)}.isdisjoint({"ws1_left.force.z"})


def test_a_dead_strain_bridge_skips_that_side_with_a_warning(tables):
    _, demo = tables
    ride = _dead(read_ride_table(demo.tables[0]), "ws1_left.strain.a2")
    with pytest.warns(AxleboxWarning, match="no measured ws1_left forces"):
        out = with_measured_forces(ride)
    assert "ws1_left.force.z" not in out.signals
    assert "ws1_right.force.z" in out.signals


def test_siso_reconstruction_carries_the_static_load(tables):
    tabs, _ = tables
    res = fit_targets(
        tabs[:4],
        ["truth.ws1_left.force.z"],
        options=FitOptions(methods=("siso",), structures=("arx",), max_order=4),
    )
    model = res
    recon = reconstruct_ride(tabs[-1], model).signals["recon.ws1_left.force.z"]
    assert np.nanmean(recon) == pytest.approx(12800 * G / 4, rel=0.02)


def test_model_file_is_strict_json_even_with_failed_candidates(tables, tmp_path):
    _, demo = tables
    model = load_model(demo.model)
    bad = dataclasses.replace(
        model,
        candidates=(
            *model.candidates,
            Candidate("x", "siso", "bj: failed", float("nan")),
            Candidate("x", "siso", "oe", float("-inf")),
        ),
    )
    path = save_model(bad, tmp_path / "m.json")
    json.loads(path.read_text(), parse_constant=lambda c: pytest.fail(f"non-JSON {c}"))
    again = load_model(path)
    assert np.isnan(again.candidates[-1].pearson)


def test_negative_seed_is_a_usage_error(tmp_path):
    res = CliRunner().invoke(cli, ["simulate", "--out", str(tmp_path), "--seed", "-1"])
    assert res.exit_code == 2
    assert "-1 is not in the range x>=0" in res.output


def test_methods_are_compared_the_way_reconstruct_reports(tables):
    """On a fixed split the kept model is the one validated: its score is what reconstruct
    reports on the validation rides."""
    tabs, _ = tables
    res = fit_targets(
        tabs[:4],
        ["ws1_left.force.z"],
        validation=[tabs[1].meta["ride_id"], tabs[3].meta["ride_id"]],
        options=FitOptions(
            methods=("miso", "siso"), structures=("arx",), max_order=4, lags=(5,), ridges=(1e-4,)
        ),
    )
    (target,) = res.targets
    assert target.method == "miso"  # the multi-channel inverse wins on validation rides
    assert target.validation["scheme"] == "fixed split"
    model = res
    valid = [t for t in tabs[:4] if t.meta["ride_id"] in res.validation_rides]
    with warnings.catch_warnings():  # a validation ride may lie outside the fitted speeds
        warnings.simplefilter("ignore", AxleboxWarning)
        recon = [reconstruct_ride(t, model) for t in valid]
    reported = np.mean([s.pearson for t in recon for s in score_ride(t)])
    assert target.validation["pearson"] == pytest.approx(reported)


def test_cross_validated_scores_are_those_of_refits_without_the_ride(tables):
    """Each fold's score is reproduced by an independent fit (``fit_miso``) on the other rides,
    scored like ``reconstruct``; the final model is fitted on all of them."""
    from axlebox.process.miso import fit_miso
    from axlebox.process.tables import filled, ride_speed

    tabs, _ = tables
    rides = tabs[:4]
    opts = FitOptions(methods=("miso",), lags=(3,), ridges=(1e-4,))
    (target,) = fit_targets(rides, ["ws1_left.force.z"], options=opts).targets
    v = target.validation
    assert v["scheme"] == "leave-one-ride-out" and v["refit_on_all_rides"]
    assert v["folds"] == [[t.meta["ride_id"]] for t in rides]
    spec = target.inverse.spec

    def fit_on(train):
        data = [
            ({c: filled(t, c)[0] for c in spec.channels}, ride_speed(t), filled(t, target.name)[0])
            for t in train
        ]
        inv = fit_miso(data, spec, ridge=1e-4, fs=150.0, target=target.name)
        return dataclasses.replace(target, inverse=inv)

    for i, ride in enumerate(rides):
        fold = fit_on([t for j, t in enumerate(rides) if j != i])
        (score,) = score_ride(reconstruct_ride(ride, ModelFile((fold,), 150.0, (), (), ())))
        assert v["pearson_folds"][i] == pytest.approx(score.pearson, abs=1e-9)
    assert v["pearson"] == pytest.approx(np.mean(v["pearson_folds"]))
    final = fit_on(rides)
    np.testing.assert_allclose(
        final.inverse.coef / final.inverse.scale,
        target.inverse.coef / target.inverse.scale,
        rtol=1e-6,
    )


def test_reconstruct_refuses_to_overwrite_its_inputs(tables, tmp_path):
    _, demo = tables
    src = demo.tables[-1]
    res = CliRunner().invoke(
        cli, ["reconstruct", str(src), "--model", str(demo.model), "--out", str(src.parent)]
    )
    assert res.exit_code == 1
    assert "would overwrite its own ride table" in res.stderr
    other = tmp_path / "x" / src.name
    other.parent.mkdir()
    other.write_bytes(src.read_bytes())
    res = CliRunner().invoke(
        cli,
        [
            "reconstruct",
            str(src),
            str(other),
            "--model",
            str(demo.model),
            "--out",
            str(tmp_path / "o"),
        ],
    )
    assert res.exit_code == 1
    assert "would both write" in res.stderr
    assert not (tmp_path / "o").exists()


def test_fit_and_reconstruct_take_a_vehicle_file(tables, tmp_path):
    _, demo = tables
    rides = [str(p) for p in demo.tables[:4]]
    res = CliRunner().invoke(
        cli,
        [
            "fit",
            *rides,
            "--input",
            "ws1_left.force.z",
            "--out",
            str(tmp_path / "m.json"),
            "--vehicle",
            str(tmp_path / "no.toml"),
        ],
    )
    assert res.exit_code == 1
    assert res.stderr.strip().endswith(f"{tmp_path / 'no.toml'}: vehicle file not found")
    # the same strain on a thicker axle means larger forces (W ∝ d³)
    wagon = tmp_path / "thick.toml"
    wagon.write_text("[axle]\ndiameter = 0.2\n")
    from axlebox.process.pipeline import load_rides
    from axlebox.vehicle import load_vehicle

    (plain,) = load_rides(demo.tables[:1])
    (thick,) = load_rides(demo.tables[:1], vehicle=load_vehicle(wagon))
    # Y_out = (P·d_w − M₂)/r₀ with M ∝ W = πd³/32: exactly (0.2/0.16)³ times larger
    y_thick = np.nanstd(thick.signals["ws1_left.force.y"])
    y_plain = np.nanstd(plain.signals["ws1_left.force.y"])
    assert y_thick / y_plain == pytest.approx((0.2 / 0.16) ** 3, rel=1e-6)


def test_a_non_finite_reconstruction_is_refused_not_stored(tables, monkeypatch):
    """An inverse that blows up (inf/NaN) would be stored as valid numbers: refuse the ride."""
    from axlebox.errors import DataError
    from axlebox.process.targets import Target

    tabs, demo = tables
    model = load_model(demo.model)
    monkeypatch.setattr(
        Target, "reconstruct", lambda self, table, cache=None: np.full(len(table), np.inf)
    )
    with pytest.raises(DataError, match=r"reconstruction is not finite at \d+ valid samples"):
        reconstruct_ride(tabs[-1], model)

"""End to end: simulate, ingest, fit, reconstruct — through the library and the CLI."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from axlebox.cli import cli
from axlebox.demo import DEMO_TARGETS, run_demo
from axlebox.ingest import read_ride_table
from axlebox.process.invert.band import observable_band
from axlebox.process.modelfile import load_model
from axlebox.process.reconstruct import reconstruct_targets
from axlebox.process.tables import ride_speed
from axlebox.signals import is_irregularity


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    return run_demo(
        out, seed=2, train_rides=6, train_duration_s=12.0, test_rides=1, test_duration_s=30.0
    )


def test_demo_reconstructs_test_rides_above_the_floor(demo):
    s = demo.test_scores
    # floors well under what the full demo reaches (README), above the naive FIR floor's
    # lateral score: a regression of the method fails them
    for side in ("left", "right"):
        assert s[f"ws1_{side}.force.z"] > 0.95
        assert s[f"ws1_{side}.force.y"] > 0.85
        assert s[f"ws1_{side}.irr.z"] > 0.9
    assert "Vertical force" in demo.text and "Lateral force" in demo.text


def test_reconstruction_tables_hold_the_reconstructed_signals(demo):
    (path,) = demo.reconstructions
    table = read_ride_table(path)
    for target in DEMO_TARGETS:
        name = "recon." + target.removeprefix("truth.")
        recon = table.signals[name]
        assert np.isfinite(recon[table.valid[name]]).all()
    q = table.signals["recon.ws1_left.force.z"]
    assert np.nanmean(q) == pytest.approx(12800 * 9.80665 / 4, rel=0.03)  # static wheel load
    meta = table.meta["reconstruction"]
    assert meta["model_sha256"] == load_model(demo.model).sha256
    assert meta["observable"]["coverage"]["D1"] == pytest.approx(1.0)
    model = load_model(demo.model)
    by_name = {t.name: t for t in model.targets}
    assert meta["structures"]["ws1_left.force.z"] == by_name["ws1_left.force.z"].describe()
    assert meta["structures"]["ws1_left.force.z"].startswith(("miso(lags=±", "narx(", "blend("))


def test_the_observable_wavelengths_are_the_irregularities_corners(demo):
    """A force fitted at a lower high-pass corner does not widen the wavelengths called
    observable: they are the irregularity targets' (the first target here is a force)."""
    model = load_model(demo.model)
    assert not is_irregularity(model.targets[0].name)
    low = (dataclasses.replace(model.targets[0], highpass_hz=0.1), *model.targets[1:])
    (path,) = demo.reconstructions
    table = read_ride_table(path)
    got = reconstruct_targets(table, low).meta["reconstruction"]["observable"]
    corner = max(t.highpass_hz for t in model.targets if is_irregularity(t.name))
    band = observable_band(float(np.nanmean(ride_speed(table))), table.rate_hz, highpass_hz=corner)
    assert got["lambda_max_m"] == pytest.approx(band.lambda_max)


def test_model_file_round_trip(demo, tmp_path):
    model = load_model(demo.model)
    assert [t.name for t in model.targets] == list(DEMO_TARGETS)
    assert set(model.identification_rides).isdisjoint(model.validation_rides)
    d = json.loads(demo.model.read_text())
    assert d["schema"] == "axlebox.model" and d["schema_version"] == 2
    again = tmp_path / "again.json"
    from axlebox.process.modelfile import save_model

    save_model(model, again)
    assert json.loads(again.read_text())["targets"] == d["targets"]


def test_cli_fit_then_reconstruct(demo, tmp_path):
    tables = [str(p) for p in demo.tables]
    train, test = tables[:6], tables[6:]
    runner = CliRunner()
    res = runner.invoke(
        cli,
        [
            "fit",
            *train,
            "--input",
            "ws1_left.force.z",
            "--method",
            "miso",
            "--force-highpass",
            "0.15",
            "--out",
            str(tmp_path / "m.json"),
            "--json",
        ],
    )
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout)
    assert summary["targets"][0]["input"] == "ws1_left.force.z"
    assert summary["targets"][0]["pearson"] > 0.9
    (target,) = load_model(tmp_path / "m.json").targets
    assert target.highpass_hz == target.inverse.spec.highpass_hz == 0.15  # the corner asked
    res = runner.invoke(
        cli,
        [
            "reconstruct",
            *test,
            "--model",
            str(tmp_path / "m.json"),
            "--out",
            str(tmp_path / "recon"),
        ],
    )
    assert res.exit_code == 0, res.output
    assert "Vertical force" in res.output
    assert test[0].endswith("-r006.parquet")  # ride ids: fals-01-<tag>-r006
    assert (tmp_path / "recon" / Path(test[0]).name).exists()


@pytest.mark.parametrize(
    ("corners", "why"),
    [("0.3,x", "separated by commas"), ("0", "positive"), ("0.3,0.2,0.3", "distinct")],
)
def test_fit_refuses_malformed_corners_in_one_line(tmp_path, corners, why):
    args = ["fit", str(tmp_path / "r.parquet"), "--input", "ws1_left.force.z"]
    res = CliRunner().invoke(
        cli, [*args, "--out", str(tmp_path / "m.json"), "--force-highpass", corners]
    )
    assert res.exit_code == 2
    assert "--force-highpass" in res.output and why in res.output
    assert "Traceback" not in res.output


def test_cli_siso_fit_names_the_structure(demo, tmp_path):
    tables = [str(p) for p in demo.tables[:6]]
    res = CliRunner().invoke(
        cli,
        [
            "fit",
            *tables,
            "--input",
            "truth.ws1_left.force.z",
            "--method",
            "siso",
            "--structure",
            "arx",
            "--out",
            str(tmp_path / "s.json"),
        ],
    )
    assert res.exit_code == 0, res.output
    assert "siso arx(na=" in res.output
    model = load_model(tmp_path / "s.json")
    (target,) = model.targets
    assert target.inverse.output == "axlebox_fl.acc.z"
    assert np.all(np.abs(np.roots(target.inverse.filter.a_inv)) < 1)  # the inverse is stable


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ["reconstruct", "{t}", "--model", "{tmp}/nope.json", "--out", "{tmp}/o"],
            "axlebox: error: {tmp}/nope.json: model file not found",
        ),
        (
            ["fit", "{t}", "{t}", "--input", "ws9_left.force.z", "--out", "{tmp}/m.json"],
            "axlebox: error: ride {r0} has no signal 'ws9_left.force.z'",
        ),
        (
            ["fit", "{t}", "--input", "ws1_left.force.z", "--out", "{tmp}/m.json"],
            "axlebox: error: fitting needs at least 2 rides (identification + validation), got 1",
        ),
        (
            [
                "fit",
                "{tmp}/ride.csv",
                "{t}",
                "--input",
                "ws1_left.force.z",
                "--out",
                "{tmp}/m.json",
            ],
            "axlebox: error: {tmp}/ride.csv: expected a ride table (.parquet) or a ride log"
            " (.mcap, .db3, .bag, or a rosbag2 bag directory)",
        ),
    ],
)
def test_cli_errors_are_one_line(demo, tmp_path, args, message):
    (tmp_path / "ride.csv").write_text("time,x\n")
    (tmp_path / "bad.json").write_text("{}")
    fill = {"t": str(demo.tables[0]), "tmp": str(tmp_path), "r0": demo.tables[0].stem}
    res = CliRunner().invoke(cli, [a.format(**fill) for a in args])
    assert res.exit_code == 1
    # progress lines may precede it on stderr; the error is one line, the last, no traceback
    assert res.stderr.strip().splitlines()[-1] == message.format(**fill)
    assert "Traceback" not in res.output
    assert not (tmp_path / "m.json").exists()
    assert not (tmp_path / "o").exists()


def test_fit_reports_every_candidate_it_scores(demo, tmp_path):
    from axlebox.process.fit import FitOptions, candidate_count
    from axlebox.process.pipeline import fit_files

    opts = FitOptions(methods=("miso", "fir", "siso"), lags=(3, 5), structures=("arx",))
    opts = dataclasses.replace(opts, max_order=3, max_delay=1)
    targets = ["ws1_left.force.z", "ws1_left.force.y"]
    seen = []
    fit_files(
        demo.tables[:4],
        tmp_path / "m.json",
        targets=targets,
        options=opts,
        search_progress=lambda done, total, what: seen.append((done, total, what)),
    )
    total = candidate_count(opts, targets)
    # miso: 2 lag sets, fir: 2 lengths, siso: 2 targets x arx; forces at 2 high-pass corners
    # (fir at one: its raw accelerations do not depend on the corner)
    assert total == 2 * 2 + 2 + 2 * 2
    assert candidate_count(opts, ["truth.ws1_left.irr.z"]) == 2 + 2 + 1  # one corner
    assert [(d, t) for d, t, _ in seen] == [(d, total) for d in range(1, total + 1)]
    assert seen[0][2] == "miso lags=3 features=acc+vel+disp+vel_v"
    assert seen[-1][2].startswith("siso ws1_left.force.y arx(na=")


def test_cli_fit_progress_verbose_and_quiet(demo, tmp_path):
    tables = [str(p) for p in demo.tables[:4]]
    args = ["fit", *tables, "--input", "ws1_left.force.z", "--method", "fir"]
    res = CliRunner().invoke(cli, [*args, "--out", str(tmp_path / "a.json")])
    assert res.exit_code == 0, res.output
    assert "loading 4/4 " in res.stderr  # plain lines off a terminal: rides, then candidates
    assert "fitting 1/2 fir lags=20 features=acc\nfitting 2/2 fir lags=40" in res.stderr
    assert "candidate 1/2" not in res.stderr
    res = CliRunner().invoke(cli, [*args, "--out", str(tmp_path / "b.json"), "--verbose"])
    assert res.exit_code == 0, res.output
    assert "candidate 2/2 fir lags=40 features=acc: " in res.stderr
    assert f"loaded {demo.tables[0].name} in " in res.stderr
    res = CliRunner().invoke(cli, [*args, "--out", str(tmp_path / "c.json"), "-q"])
    assert res.exit_code == 0, res.output
    assert res.stdout == "" and res.stderr == ""
    assert load_model(tmp_path / "c.json").targets[0].method == "fir"
    res = CliRunner().invoke(cli, [*args, "--out", str(tmp_path / "d.json"), "-q", "-v"])
    assert res.exit_code == 2 and "--quiet and --verbose exclude each other" in res.stderr

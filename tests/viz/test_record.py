"""Recordings read back with Rerun's own reader match the ride table exactly."""

import dataclasses
import shutil
import subprocess
import sys
from pathlib import Path
from types import MappingProxyType

import numpy as np
import pytest

from axlebox.errors import AxleboxError, ConfigError, DataError, InputError
from axlebox.ingest import read_ride_table
from axlebox.viz import APPLICATION_ID, plan_plots, write_recording, write_recordings
from axlebox.viz.bands import with_observable_truth, with_uncertainty_band
from axlebox.viz.record import series_key
from tests.viz.conftest import make_ride
from tests.viz.rrd import blueprint_views, read, scalars, strip, text

RERUN = Path(sys.executable).with_name("rerun")


def _check_series(table, entities):
    """Every plot: one row per sample, the table's times, distances and values (NaN kept)."""
    for plot in plan_plots(table):
        ent = entities[plot.entity]
        assert ent.rows == len(table), plot.entity
        assert ent.timelines == {"timestamp", "distance_mm"}
        stamp, values, dist = scalars(ent)
        assert np.array_equal(stamp, table.time)
        assert np.array_equal(dist, np.rint(table.distance * 1e3).astype(np.int64))
        for i, s in enumerate(plot.signals):
            assert np.array_equal(values[:, i], table.signals[s], equal_nan=True), s
        assert ent.static["SeriesLines:names"] == list(plot.names)
        assert len(ent.static["SeriesLines:colors"]) == len(plot.signals)


def test_synthetic_ride_round_trip(ride, tmp_path):
    out = write_recording(ride, tmp_path / "ride.rrd")
    assert out == tmp_path / "ride.rrd"
    assert [p.name for p in tmp_path.iterdir()] == ["ride.rrd"]  # no temp file left
    info, entities = read(out)
    assert info == {"application_id": APPLICATION_ID, "recording_id": "syn-r001", "blueprints": 1}
    _check_series(ride, entities)
    # the gap of the measured force: a state lane with its changes, at the right times
    lane = entities["/validity/force/ws1_left/z/measured"].table()
    assert lane.column("StateChange:state").to_pylist() == [["valid"], ["gap"], ["valid"]]
    assert lane.column("timestamp").cast("int64").to_pylist() == ride.time[[0, 100, 150]].tolist()
    assert not any(p.startswith("/validity/acceleration") for p in entities)
    # spectra of reconstructed vs measured and vs truth
    base = "/spectra/force/ws1_left/z"
    for part in (
        "psd/data/reconstructed",
        "psd/data/measured",
        "psd/data/truth",
        "psd_db/data/truth",
        "coherence/data/measured",
        "coherence/data/truth",
    ):
        assert f"{base}/{part}" in entities
    curve = strip(entities[f"{base}/coherence/data/truth"])
    freq, coh = curve[:, 0], curve[:, 1]
    assert freq[0] == 0.0 and freq[-1] == pytest.approx(75.0)
    assert np.all((coh >= 0) & (coh <= 1 + 1e-12)) and coh[5:40].mean() > 0.5
    assert entities[f"{base}/coherence/data"].static["Transform3D:scale"][0][1] < 0  # y up
    summary = text(entities["/ride/summary"])
    assert "# Ride syn-r001" in summary and "ws1_left.force.z | 98.33 %" in summary


def _verify(path):
    if not RERUN.exists() and shutil.which("rerun") is None:
        pytest.skip("no rerun CLI")
    exe = str(RERUN if RERUN.exists() else shutil.which("rerun"))
    res = subprocess.run(
        [exe, "rrd", "verify", str(path)], capture_output=True, text=True, timeout=120
    )
    assert res.returncode == 0, res.stderr
    assert "verified without error" in res.stdout + res.stderr


def test_rrd_verify_passes(ride, tmp_path):
    _verify(write_recording(ride, tmp_path / "ride.rrd"))


def test_recording_id_falls_back_to_the_file_stem(tmp_path):
    table = make_ride(400, ride_id=None, gap=None)
    info, _ = read(write_recording(table, tmp_path / "nameless.rrd"))
    assert info["recording_id"] == "nameless"


def test_series_key():
    assert series_key("recon.ws1_left.irr.z") == "reconstructed"
    assert series_key("axlebox_fl.acc.z") == "z"
    assert series_key("vehicle.speed") == "value"
    assert series_key("truth.distance") == "value_truth"


def test_demo_reconstruction_round_trip(demo, siso_model, tmp_path):
    (recon,) = demo.reconstructions
    table = read_ride_table(recon)
    (out,) = write_recordings([recon], tmp_path / "viz", model_path=siso_model)
    assert out == tmp_path / "viz" / f"{recon.stem}.rrd"
    info, entities = read(out)
    assert info["recording_id"] == table.ride_id
    _check_series(with_uncertainty_band(with_observable_truth(table)), entities)
    band = ("reconstructed − 1.96σ", "reconstructed + 1.96σ")
    for side in ("left", "right"):
        names = entities[f"/force/ws1_{side}/z"].static["SeriesLines:names"]
        roles = ("measured", "reconstructed", *band, "truth")
        assert names == [f"{r} ws1_{side}.force.z" for r in roles]
        _, values, _ = scalars(entities[f"/force/ws1_{side}/z"])
        std = table.signals[f"recon.ws1_{side}.force.z.std"]
        np.testing.assert_allclose(values[:, 3] - values[:, 1], 1.96 * std, rtol=1e-9)
        np.testing.assert_allclose(values[:, 1] - values[:, 2], 1.96 * std, rtol=1e-9)
        names = entities[f"/irregularity/ws1_{side}/z"].static["SeriesLines:names"]
        assert names == [
            f"reconstructed ws1_{side}.irr.z",
            *(f"{r} ws1_{side}.irr.z" for r in band),
            f"truth ws1_{side}.irr.z",
            f"truth in the observable band ws1_{side}.irr.z",
        ]
        coh = strip(entities[f"/spectra/irregularity/ws1_{side}/z/coherence/data/truth_band"])
        assert np.mean(coh[(coh[:, 0] > 1) & (coh[:, 0] < 5), 1]) > 0.9  # D1 at 12.5 m/s
        assert f"/spectra/irregularity/ws1_{side}/z/coherence/data/truth" in entities
    for box in ("fl", "fr", "rl", "rr"):
        assert entities[f"/acceleration/axlebox_{box}"].rows == len(table)
    assert entities["/speed/vehicle"].rows == len(table)
    # the SISO model's diagnostics
    root = "/model/force/ws1_left/z"
    for part in (
        "bode/magnitude_db/data/model",
        "bode/magnitude_db/data/inverse",
        "bode/phase_deg/data/loop",
        "pole_zero/plane/unit_circle",
        "pole_zero/plane/poles",
        "pole_zero/plane/zeros",
        "residuals/autocorrelation",
        "residuals/bound_upper",
        "stability/data/stable",
        "summary",
    ):
        assert f"{root}/{part}" in entities, part
    doc = text(entities[f"{root}/summary"])
    assert "structure: **arx**" in doc and "inverse: **reflect**" in doc
    assert "target | method" in text(entities["/model/summary"])
    assert "observable wavelengths" in text(entities["/ride/summary"])
    _verify(out)


def test_demo_multichannel_model_gives_text_only(demo, tmp_path):
    (recon,) = demo.reconstructions
    out = write_recording(read_ride_table(recon), tmp_path / "r.rrd", model=demo.model)
    _, entities = read(out)
    model = [p for p in entities if p.startswith("/model/")]
    assert "/model/summary" in model
    assert all(p.endswith("/summary") for p in model)  # miso targets: no PolyModel to draw


def test_mcap_input(demo, tmp_path):
    ride = demo.rides[-1]  # the test ride, fals-01-<tag>-r006.mcap
    assert ride.name.endswith("-r006.mcap")
    (out,) = write_recordings([ride], tmp_path)
    info, entities = read(out)
    assert info["recording_id"] == ride.stem and "/acceleration/axlebox_fl" in entities


def _empty(ride):
    return dataclasses.replace(
        ride,
        time=np.zeros(0, np.int64),
        distance=np.zeros(0),
        signals=MappingProxyType({}),
        valid=MappingProxyType({}),
    )


@pytest.mark.parametrize(
    ("make", "kwargs", "error", "match"),
    [
        (_empty, {}, DataError, "ride syn-r001: no samples to record"),
        (lambda r: r, {"model": "{tmp}/nope.json"}, ConfigError, "nope.json: model file not found"),
        (lambda r: r, {"out": "{tmp}"}, InputError, "is a directory; give the .rrd file"),
    ],
)
def test_bad_inputs(ride, tmp_path, make, kwargs, error, match):
    out = Path(kwargs.pop("out", "{tmp}/x.rrd").format(tmp=tmp_path))
    kwargs = {k: v.format(tmp=tmp_path) for k, v in kwargs.items()}
    with pytest.raises(error, match=match):
        write_recording(make(ride), out, **kwargs)
    assert not (tmp_path / "x.rrd").exists()
    assert not list(tmp_path.glob(".*.tmp"))


@pytest.mark.parametrize(
    ("name", "match"),
    [
        ("missing.parquet", "missing.parquet: ride file not found"),
        ("notes.txt", "expected a ride table"),
    ],
)
def test_bad_ride_files(tmp_path, name, match):
    if name.endswith(".txt"):
        (tmp_path / name).write_text("hello")
    with pytest.raises(AxleboxError, match=match):
        write_recordings([tmp_path / name], tmp_path / "out")


def test_blueprint_lays_the_recording_out(ride, tmp_path):
    names, origins = blueprint_views(write_recording(ride, tmp_path / "r.rrd"))
    assert {"Forces", "Accelerations", "Spectra", "Ride"} <= names
    assert "Model" not in names  # no model given
    assert origins["force ws1_left z [N]"] == "/force/ws1_left/z"
    assert origins["speed vehicle [m/s]"] == "/speed/vehicle"
    assert origins["force ws1_left z: coherence"] == "/spectra/force/ws1_left/z/coherence"
    assert origins["Validity (gaps in red)"] == "/validity"


def test_ride_without_distance_has_the_timestamp_timeline_only(tmp_path):
    table = dataclasses.replace(make_ride(500, gap=None), distance=np.full(500, np.nan))
    _, entities = read(write_recording(table, tmp_path / "r.rrd"))
    ent = entities["/force/ws1_left/z"]
    assert ent.timelines == {"timestamp"} and ent.rows == 500


def test_active_tab_must_exist(ride):
    from axlebox.viz import build_blueprint, plan_plots

    with pytest.raises(InputError, match=r"active_tab must be one of \['Forces', .*got 'Nope'"):
        build_blueprint(plan_plots(ride), active_tab="Nope")

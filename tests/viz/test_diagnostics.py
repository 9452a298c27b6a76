"""Model diagnostics as data: Bode, pole–zero map with reflected zeros, residuals, stability."""

import numpy as np
import pytest

from axlebox.process.invert import invert
from axlebox.process.siso import SisoInverse
from axlebox.process.sysid import PolyModel
from axlebox.process.targets import Target
from axlebox.viz import write_recording
from axlebox.viz.diagnostics import bode, diagnose_target, pole_zero, target_entity
from tests.viz.conftest import make_ride
from tests.viz.rrd import read, strip, tensor, text

TS = 1.0 / 150.0


@pytest.fixture
def target():
    """A model with one zero outside the unit circle (z = 1.5), inverted by reflection."""
    b = np.convolve([0.0, 1.0], [1.0, -1.5])  # nk = 1, zero at 1.5
    a = np.array([1.0, -1.2, 0.5])
    model = PolyModel(A=a, B=b, Ts=TS, structure="arx")
    inv = invert(model.to_ba()[0], model.to_ba()[1], method="reflect", ts=TS)
    siso = SisoInverse(inv, model, "axlebox_fl.acc.z", structure="arx(na=2, nb=2, nk=1)")
    return Target(
        name="truth.ws1_left.force.z",
        method="siso",
        inverse=siso,
        validation={"pearson": 0.9, "structure": "arx(na=2, nb=2, nk=1)"},
    )


def test_pole_zero_marks_the_reflected_zero(target):
    pz = pole_zero(target.inverse.model, target.inverse.filter)
    assert np.allclose(pz.zeros, [1.5])
    assert np.allclose(pz.handled, [1.5])
    assert np.allclose(pz.reflected, [1 / 1.5])
    assert np.allclose(np.sort_complex(pz.poles), np.sort_complex(np.roots([1.0, -1.2, 0.5])))
    assert np.all(np.abs(pz.inverse_poles) < 1)  # the inverse is stable


def test_bode_of_model_inverse_and_loop(target):
    bd = bode(target.inverse.model, target.inverse.filter, n=256)
    assert bd.frequency.shape == (256,) and bd.frequency[-1] == pytest.approx(75.0)
    g = target.inverse.model.frequency_response(2 * np.pi * bd.frequency).G[0]
    assert np.allclose(bd.magnitude_db["model"], 20 * np.log10(np.abs(g)))
    # reflection keeps the magnitude exactly: |G·G*| = 1 (0 dB) at every frequency
    assert np.allclose(bd.magnitude_db["loop"], 0.0, atol=1e-9)
    assert np.all(np.isfinite(bd.phase_deg["inverse"]))


def test_diagnostics_on_a_ride(target):
    ride = make_ride(3000, gap=None)
    d = diagnose_target(target, ride)
    assert d.entity == target_entity(target.name) == "/model/force/ws1_left/z"
    assert d.residuals is not None and d.residuals.lags[0] == 0
    assert d.residuals.autocorr[0] == pytest.approx(1.0)
    assert d.residuals.bound == pytest.approx(2.5758 / np.sqrt(3000), rel=1e-3)
    assert d.stability is not None and set(np.unique(d.stability.order)) <= set(range(2, 21))
    assert "zeros handled (reflect): 1.5+0j" in d.text and "orders na=2 nb=2" in d.text
    # without the signals in the ride: Bode and pole-zero only
    bare = diagnose_target(target, None)
    assert bare.residuals is None and bare.stability is None and bare.bode is not None


def test_recorded_pole_zero_map(target, tmp_path):
    from axlebox.process.modelfile import ModelFile

    model = ModelFile((target,), 150.0, ("a",), ("b",), ())
    out = write_recording(make_ride(3000, gap=None), tmp_path / "m.rrd", model=model)
    _, ents = read(out)
    root = "/model/force/ws1_left/z/pole_zero/plane"
    assert ents[f"{root}/handled_zeros"].static["Points2D:positions"] == [[1.5, 0.0]]
    (pos,) = ents[f"{root}/reflected_zeros"].static["Points2D:positions"]
    assert pos == pytest.approx([1 / 1.5, 0.0])
    circle = np.asarray(ents[f"{root}/unit_circle"].static["LineStrips2D:strips"][0])
    assert np.allclose(np.hypot(circle[:, 0], circle[:, 1]), 1.0, atol=1e-6)
    assert ents[root].static["Transform3D:scale"] == [[1.0, -1.0, 1.0]]
    loop = strip(ents["/model/force/ws1_left/z/bode/magnitude_db/data/loop"])
    assert loop[-1, 0] == pytest.approx(75.0)
    assert np.allclose(loop[:, 1], 0.0, atol=1e-9)
    auto = ents["/model/force/ws1_left/z/residuals/autocorrelation"].static
    assert tensor(auto["BarChart:abscissa"])[:3].tolist() == [0.0, 1.0, 2.0]
    assert "truth.ws1_left.force.z" in text(ents["/model/summary"])


def test_stability_points_are_recorded_in_hz_and_order(target, tmp_path):
    from axlebox.process.modelfile import ModelFile

    ride = make_ride(3000, gap=None)
    d = diagnose_target(target, ride)
    model = ModelFile((target,), 150.0, ("a",), ("b",), ())
    _, ents = read(write_recording(ride, tmp_path / "s.rrd", model=model))
    got = []
    for part in ("stable", "new"):
        ent = ents.get(f"/model/force/ws1_left/z/stability/data/{part}")
        if ent is not None:
            got += [tuple(p) for p in ent.static["Points2D:positions"]]
    want = list(zip(d.stability.frequency_hz, d.stability.order.astype(float), strict=True))
    assert len(got) == len(want)
    # positions are stored as float32
    assert np.allclose(np.array(sorted(got)), np.array(sorted(want)), rtol=1e-5)

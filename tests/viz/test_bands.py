"""True irregularities band-passed to the observable band, next to their reconstruction."""

import dataclasses
from types import MappingProxyType

import numpy as np
import pytest

from axlebox.process.invert import bandpass
from axlebox.viz.bands import observable_hz, with_observable_truth
from tests.viz.conftest import make_ride


def _with_irregularity(observable):
    ride = make_ride(3000, gap=None)
    t = np.arange(3000) / 150.0
    truth = 0.01 * np.sin(2 * np.pi * 0.05 * t) + 0.001 * np.sin(2 * np.pi * 5.0 * t)
    signals = {**ride.signals, "truth.ws1_left.irr.z": truth, "recon.ws1_left.irr.z": truth * 0.9}
    valid = {
        **ride.valid,
        "truth.ws1_left.irr.z": np.ones(3000, bool),
        "recon.ws1_left.irr.z": np.ones(3000, bool),
    }
    units = {**ride.units, "truth.ws1_left.irr.z": "m", "recon.ws1_left.irr.z": "m"}
    meta = {**ride.meta, "reconstruction": {"observable": observable}}
    order = sorted(signals)
    return dataclasses.replace(
        ride,
        signals=MappingProxyType({k: signals[k] for k in order}),
        valid=MappingProxyType({k: valid[k] for k in order}),
        units=MappingProxyType({k: units[k] for k in order}),
        meta=MappingProxyType(meta),
    )


def test_truth_in_the_observable_band():
    ride = _with_irregularity({"lambda_min_m": 20.0 / 60.0, "lambda_max_m": 20.0 / 0.3})
    assert observable_hz(ride) == pytest.approx((0.3, 60.0))
    out = with_observable_truth(ride)
    band = out.signals["truth_band.ws1_left.irr.z"]
    want = bandpass(ride.signals["truth.ws1_left.irr.z"], fs=150.0, band=(0.3, 60.0))
    assert np.allclose(band, want)
    # the 0.05 Hz wave (400 m at 20 m/s) is gone, the 5 Hz one stays
    assert np.std(band[500:-500]) == pytest.approx(0.001 / np.sqrt(2), rel=0.05)
    assert out.units["truth_band.ws1_left.irr.z"] == "m"
    assert set(out.signals) - set(ride.signals) == {"truth_band.ws1_left.irr.z"}


@pytest.mark.parametrize("observable", [None, {}, {"lambda_min_m": "x", "lambda_max_m": 1.0}])
def test_nothing_added_without_an_observable_band(observable):
    ride = _with_irregularity(observable)
    assert with_observable_truth(ride) is ride

"""Spectra of reconstructed vs reference signals (the paper's Fig. 3) as data."""

import dataclasses

import numpy as np

from axlebox.process.invert import spectra
from axlebox.viz import plan_plots, plan_spectra
from axlebox.viz.spectra import compare_spectra
from tests.viz.conftest import make_ride


def test_spectra_equal_the_process_metrics_on_the_longest_valid_stretch(ride):
    (cmp,) = plan_spectra(ride, plan_plots(ride))
    assert cmp.entity == "/spectra/force/ws1_left/z"
    assert cmp.roles == ("measured", "truth")
    assert cmp.reconstructed == "recon.ws1_left.force.z"
    # the measured force has a gap at 100..150: the longest common stretch is 150..3000
    assert cmp.samples == 2850
    run = slice(150, 3000)
    ref = spectra(
        ride.signals["truth.ws1_left.force.z"][run],
        ride.signals["recon.ws1_left.force.z"][run],
        fs=150.0,
    )
    assert np.array_equal(cmp.frequency, ref.f)
    assert np.array_equal(cmp.psd["truth"], ref.psd_true)
    assert np.array_equal(cmp.psd_db["reconstructed"], ref.psd_est_db)
    assert np.array_equal(cmp.coherence["truth"], ref.coherence)
    assert set(cmp.psd) == {"reconstructed", "measured", "truth"}


def test_no_spectra_without_a_reference_or_enough_samples(ride):
    plots = {p.entity: p for p in plan_plots(ride)}
    assert compare_spectra(ride, plots["/acceleration/axlebox_fl"]) is None
    short = make_ride(200, gap=None)
    assert plan_spectra(short, plan_plots(short)) == ()
    flat = dict(ride.signals)
    flat["truth.ws1_left.force.z"] = np.zeros(len(ride))
    flat_ride = dataclasses.replace(ride, signals=flat)
    assert plan_spectra(flat_ride, plan_plots(flat_ride)) == ()

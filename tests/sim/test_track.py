import itertools

import numpy as np
import pytest
from scipy import signal

from axlebox.errors import InputError
from axlebox.sim import TRACK_CLASSES, band_rms, synthesise_track


@pytest.mark.parametrize("name", ["fra4", "fra6", "ore-low", "ore-high"])
def test_profile_psd_matches_the_target_in_band(name):
    track = synthesise_track(4000.0, track_class=name, seed=11, dx=0.05, wavelengths=(1.0, 150.0))
    fs = 1 / track.dx  # samples per metre
    f, pxx = signal.welch(track.alignment, fs=fs, nperseg=8192)
    omega = 2 * np.pi * f
    measured = pxx / (2 * np.pi)  # per (cycle/m) → per (rad/m)
    target = TRACK_CLASSES[name].psd(omega, "alignment")
    band = (omega > 2 * np.pi / 50) & (omega < 2 * np.pi / 2)
    ratio = measured[band] / target[band]
    # Welch averages ~50 segments: the mean ratio is within a few per cent, octave bands 25 %
    assert np.mean(ratio) == pytest.approx(1.0, abs=0.1)
    edges = np.geomspace(2 * np.pi / 50, 2 * np.pi / 2, 6)
    for lo, hi in itertools.pairwise(edges):
        sel = (omega[band] >= lo) & (omega[band] < hi)
        assert np.mean(ratio[sel]) == pytest.approx(1.0, abs=0.25)


@pytest.mark.parametrize("name", ["fra5", "ore-high"])
def test_d1_band_rms_equals_the_psd_integral(name):
    track = synthesise_track(6000.0, track_class=name, seed=5, dx=0.05, wavelengths=(1.0, 150.0))
    sos = signal.butter(4, [1 / 25, 1 / 3], btype="bandpass", fs=1 / track.dx, output="sos")
    vertical = 0.5 * (track.left + track.right)
    d1 = signal.sosfiltfilt(sos, vertical)[2000:-2000]
    expected = band_rms(name, "vertical", (3.0, 25.0))
    assert np.std(d1) == pytest.approx(expected, rel=0.2)


def test_d1_levels_are_plausible_for_the_classes():
    # EN 13848-5 D1 standard deviations run from ~1 mm (very good) to ~4 mm (poor) at these speeds
    d1 = {n: band_rms(n, "vertical", (3.0, 25.0)) * 1e3 for n in TRACK_CLASSES}
    assert 0.5 < d1["ore-low"] < d1["ore-high"] < 2.5
    assert d1["fra6"] < d1["fra5"] < d1["fra4"] < d1["fra3"] < d1["fra2"] < d1["fra1"]
    assert 1.0 < d1["fra6"] < 2.0 and 2.5 < d1["fra5"] < 5.0


def test_rails_are_correlated_but_different():
    track = synthesise_track(3000.0, track_class="ore-high", seed=2)
    r = np.corrcoef(track.left, track.right)[0, 1]
    assert 0.3 < r < 0.99


def test_same_seed_same_profile_other_seed_other_profile():
    a = synthesise_track(500.0, seed=1)
    b = synthesise_track(500.0, seed=1)
    c = synthesise_track(500.0, seed=2)
    np.testing.assert_array_equal(a.left, b.left)
    assert not np.allclose(a.left, c.left)


def test_smooth_track_is_flat():
    t = synthesise_track(100.0, track_class="smooth")
    assert not t.left.any() and not t.alignment.any()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"track_class": "fra9"}, "unknown track class 'fra9'"),
        ({"wavelengths": (10.0, 1.0)}, "wavelengths must satisfy"),
        ({"dx": 0.5}, r"dx must be in \(0, shortest wavelength / 4"),
    ],
)
def test_bad_track_arguments(kwargs, match):
    with pytest.raises(InputError, match=match):
        synthesise_track(100.0, **kwargs)

"""The filter designs and the zero-phase filter against scipy's own functions."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.signal import butter, sosfiltfilt

from axlebox.process.invert import bandpass, butter_sos, zero_phase


def test_butter_sos_is_scipys_design_and_a_fresh_copy_each_call():
    for args in ((4, (0.1, 0.3), "bandpass", 2.0), (2, 0.3, "highpass", 150.0)):
        want = butter(args[0], args[1], btype=args[2], fs=args[3], output="sos")
        got = butter_sos(*args)
        np.testing.assert_array_equal(got, want)
        got[:] = 0.0  # a caller that writes into its copy cannot change the next one
        np.testing.assert_array_equal(butter_sos(*args), want)


_DESIGNS = [
    (2, 0.4, "highpass", 150.0),  # the integrators' high-pass
    (4, 20.0, "lowpass", 150.0),  # the forces' low-pass
    (4, (0.5, 10.0), "bandpass", 150.0),  # a scoring band
    (1, 0.2, "lowpass", 1.0),  # one section, one zero coefficient
]


@settings(max_examples=120, deadline=None)
@given(
    st.sampled_from(_DESIGNS),
    st.integers(1, 3),
    st.integers(0, 1),
    st.one_of(st.none(), st.integers(0, 40)),
    st.integers(0, 2**31 - 1),
)
def test_zero_phase_is_sosfiltfilt_bit_for_bit(design, columns, axis, padlen, seed) -> None:
    sos = butter(design[0], design[1], btype=design[2], fs=design[3], output="sos")
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 200))
    x = rng.normal(size=(n, columns)) * 10.0 ** rng.integers(-3, 4) + rng.normal() * 5.0
    x = x if axis == 0 else x.T
    try:
        want = sosfiltfilt(sos, x, axis=axis, padlen=padlen)
    except ValueError:
        with pytest.raises(ValueError, match="padlen"):
            zero_phase(sos, x, axis=axis, padlen=padlen)
        return
    got = zero_phase(sos, x, axis=axis, padlen=padlen)
    assert got.shape == want.shape
    np.testing.assert_array_equal(got, want)


def test_zero_phase_of_one_signal_and_of_a_strided_view() -> None:
    sos = butter_sos(4, (0.5, 10.0), "bandpass", 150.0)
    x = np.random.default_rng(7).normal(size=(500, 6))
    np.testing.assert_array_equal(zero_phase(sos, x[:, 2]), sosfiltfilt(sos, x[:, 2]))
    view = x[::2, 1::2]  # neither C- nor F-ordered
    np.testing.assert_array_equal(zero_phase(sos, view, axis=0), sosfiltfilt(sos, view, axis=0))
    np.testing.assert_array_equal(
        bandpass(x[:, 0], fs=150.0, band=(0.5, 10.0)), zero_phase(sos, x[:, 0])
    )


def test_zero_phase_keeps_its_initial_conditions_per_filter() -> None:
    x = np.random.default_rng(3).normal(size=300)
    a = butter_sos(2, 0.4, "highpass", 150.0)
    b = butter_sos(2, 4.0, "highpass", 150.0)  # same shape, other numbers: its own conditions
    for sos in (a, b, a):
        np.testing.assert_array_equal(zero_phase(sos, x), sosfiltfilt(sos, x))


@pytest.mark.parametrize(
    ("sos", "x", "match"),
    [
        (np.ones((2, 5)), np.ones(50), "shape"),
        (np.ones((0, 6)), np.ones(50), "shape"),
        (butter(2, 0.3, output="sos"), np.float64(1.0), "1-D"),
        (butter(2, 0.3, output="sos"), np.ones(9), "padlen"),  # padlen 9
    ],
)
def test_zero_phase_refuses_what_sosfiltfilt_refuses(sos, x, match) -> None:
    with pytest.raises(ValueError, match=match):
        zero_phase(sos, x)
    with pytest.raises(ValueError):
        sosfiltfilt(sos, x)

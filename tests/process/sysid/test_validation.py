"""Validation: resid bounds, compare, residual spectrum, pole-stability diagram."""

from __future__ import annotations

import numpy as np
import pytest

from axlebox.errors import InputError
from axlebox.process import arx, compare, oe, resid, residual_spectrum, stability_diagram

from ._systems import Record


def test_resid_white_for_true_structure_not_for_wrong_one(
    arx_data: Record, coloured_data: Record
) -> None:
    m = arx(arx_data.y, arx_data.u, 2, 2, 1)
    r = resid(m, arx_data.y, arx_data.u, max_lag=20)
    assert r.autocorr[0] == pytest.approx(1.0)
    assert r.bound == pytest.approx(2.5758 / np.sqrt(arx_data.y.size), rel=1e-3)
    assert r.white and r.independent
    # OE on coloured noise: dynamics right (independent) but residuals coloured
    m2 = oe(coloured_data.y, coloured_data.u, 2, 2, 1)
    r2 = resid(m2, coloured_data.y, coloured_data.u)
    assert not r2.white
    assert r2.independent
    # a first-order model misses dynamics: residual correlated with past input
    m3 = arx(arx_data.y, arx_data.u, 1, 1, 1)
    assert not resid(m3, arx_data.y, arx_data.u).independent


def test_crosscorr_lag_convention() -> None:
    from axlebox.process.sysid.validation import _xcorr

    rng = np.random.default_rng(0)
    u = rng.standard_normal(500)
    e = np.concatenate([[0.0, 0.0, 0.0], u[:-3]])  # e(t) = u(t − 3)
    c = _xcorr(e, u, 5)
    assert int(np.argmax(c)) - 5 == 3


def test_compare_and_spectrum(arx_data: Record) -> None:
    y, u = arx_data.y, arx_data.u
    m = arx(y[:2000], u[:2000], 2, 2, 1, Ts=0.01)
    c = compare(m, y[2000:], u[2000:])
    assert 70 < c.fit < 100 and c.horizon is None  # zero initial state on a mid-record start
    c1 = compare(m, y[2000:], u[2000:], horizon=1)
    assert c1.fit > c.fit
    s = residual_spectrum(m, y, u, nperseg=128)
    assert s.frequency[-1] == pytest.approx(50.0)
    # white residual: flat spectrum at 2·V·Ts (one-sided)
    assert np.median(s.psd) == pytest.approx(2 * m.noise_variance * 0.01, rel=0.2)


def test_stability_diagram_flags_persistent_poles(arx_data: Record) -> None:
    y, u = arx_data.y, arx_data.u
    models = [arx(y, u, n, n, 1, Ts=0.01) for n in range(2, 8)]
    sd = stability_diagram(models, orders=list(range(2, 8)))
    true_wn = abs(np.log(np.roots([1.0, -1.5, 0.7])[0])) / 0.01
    near = np.abs(sd.wn - true_wn) / true_wn < 0.02
    assert np.all(sd.stable[near & (sd.order > 2)])
    assert not sd.stable[sd.order == 2].any()
    assert set(sd.order.tolist()) == set(range(2, 8))
    with pytest.raises(InputError, match="orders must have"):
        stability_diagram(models, orders=[1])


def test_resid_bad_input(arx_data: Record) -> None:
    m = arx(arx_data.y, arx_data.u, 2, 2, 1)
    with pytest.raises(InputError, match="confidence"):
        resid(m, arx_data.y, arx_data.u, confidence=1.5)
    with pytest.raises(InputError, match="max_lag"):
        resid(m, arx_data.y, arx_data.u, max_lag=0)

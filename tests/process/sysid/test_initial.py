"""Initial-condition estimation: free response projected out / fitted by least squares."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import lfilter

from axlebox.errors import InputError
from axlebox.process import PolyModel, bj, compare, oe

from ._systems import B_TRUE, F_TRUE


def _mid_record(n: int, seed: int, noise: float) -> tuple[np.ndarray, np.ndarray]:
    """Noise-free-ish BJ record cut out of a longer one: the filters are not at rest."""
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n + 300)
    y = lfilter(B_TRUE, F_TRUE, u) + noise * lfilter(
        [1.0, 0.5], [1.0, -0.8], rng.standard_normal(n + 300)
    )
    return y[300:], u[300:]


def test_predict_estimate_removes_the_transient() -> None:
    y, u = _mid_record(200, seed=1, noise=0.0)
    m = PolyModel(A=[1.0], B=B_TRUE, F=F_TRUE)
    assert compare(m, y, u).fit < 99.0
    assert compare(m, y, u, initial="estimate").fit == pytest.approx(100.0, abs=1e-6)
    bjm = PolyModel(A=[1.0], B=B_TRUE, F=F_TRUE, C=[1.0, 0.5], D=[1.0, -0.8])
    yn, un = _mid_record(300, seed=2, noise=0.2)
    e_zero = yn - bjm.predict(yn, un, 1)
    e_est = yn - bjm.predict(yn, un, 1, initial="estimate")
    assert float(e_est[:20] @ e_est[:20]) < 0.2 * float(e_zero[:20] @ e_zero[:20])


def test_pem_estimate_recovers_from_a_mid_record_start() -> None:
    y, u = _mid_record(150, seed=3, noise=0.0)
    zero = oe(y, u, 2, 2, 1)
    est = oe(y, u, 2, 2, 1, initial="estimate")
    np.testing.assert_allclose(est.F, F_TRUE, atol=1e-4)
    np.testing.assert_allclose(est.B, B_TRUE, atol=1e-4)
    assert est.report is not None and zero.report is not None
    assert est.report.initial == "estimate"
    assert est.report.fit > 99.99 > zero.report.fit
    assert np.max(np.abs(zero.B - B_TRUE)) > 0.01  # the transient biases the zero-state fit


def test_bj_estimate_runs_and_is_no_worse() -> None:
    y, u = _mid_record(800, seed=4, noise=0.3)
    zero = bj(y, u, 2, 1, 1, 2, 1)
    est = bj(y, u, 2, 1, 1, 2, 1, initial="estimate")
    assert est.report is not None and zero.report is not None
    assert est.report.loss <= zero.report.loss * 1.001


def test_initial_option_checked() -> None:
    m = PolyModel(A=[1.0], B=B_TRUE, F=F_TRUE)
    with pytest.raises(InputError, match="initial must be one of"):
        m.predict(np.zeros(10), np.zeros(10), None, initial="auto")

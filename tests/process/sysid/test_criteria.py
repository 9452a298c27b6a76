"""Criteria against hand computations (MATLAB definitions, DESIGN.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from axlebox.errors import InputError
from axlebox.process.sysid.criteria import CRITERIA, aic, aicc, bic, fit_percent, fpe


def test_fit_percent_hand_computed() -> None:
    y = np.array([1.0, 2.0, 3.0, 4.0])
    yhat = np.array([1.0, 2.0, 3.0, 5.0])
    # ‖y − ŷ‖ = 1, ‖y − ȳ‖ = sqrt(1.5² + 0.5² + 0.5² + 1.5²) = sqrt(5)
    assert fit_percent(y, yhat) == pytest.approx(100.0 * (1.0 - 1.0 / math.sqrt(5.0)))
    assert fit_percent(y, y) == 100.0
    assert fit_percent(y, np.full(4, y.mean())) == pytest.approx(0.0)


def test_information_criteria_hand_computed() -> None:
    v, d, n = 0.25, 4, 100
    base = 100 * math.log(0.25) + 100 * (math.log(2 * math.pi) + 1)
    assert fpe(v, d, n) == pytest.approx(0.25 * 1.04 / 0.96)
    assert aic(v, d, n) == pytest.approx(base + 8)
    assert aicc(v, d, n) == pytest.approx(base + 8 + 2 * 4 * 5 / 95)
    assert bic(v, d, n) == pytest.approx(base + 4 * math.log(100))
    assert set(CRITERIA) == {"fpe", "aic", "aicc", "bic"}


def test_criteria_degenerate_counts() -> None:
    assert fpe(1.0, 10, 10) == math.inf
    assert aicc(1.0, 9, 10) == math.inf


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: fit_percent([1.0, 1.0], [1.0, 2.0]), "y is constant"),
        (lambda: fit_percent([1.0, 2.0], [1.0, 2.0, 3.0]), "same shape"),
        (lambda: aic(0.0, 1, 10), "loss V must be positive"),
        (lambda: bic(1.0, -1, 10), "parameter count"),
        (lambda: fpe(1.0, 1, 0), "sample count"),
    ],
)
def test_criteria_bad_input(call: object, match: str) -> None:
    with pytest.raises(InputError, match=match):
        call()  # type: ignore[operator]


def test_report_criteria_match_functions(arx_data: object) -> None:
    from axlebox.process import arx

    rec = arx_data
    m = arx(rec.y, rec.u, 2, 2, 1)  # type: ignore[attr-defined]
    r = m.report
    assert r is not None
    assert r.n_params == 4
    assert r.n_samples == rec.y.size - 2  # type: ignore[attr-defined]
    assert r.aic == pytest.approx(aic(r.loss, 4, r.n_samples))
    assert r.bic == pytest.approx(bic(r.loss, 4, r.n_samples))
    assert r.fpe == pytest.approx(fpe(r.loss, 4, r.n_samples))
    assert r.aicc == pytest.approx(aicc(r.loss, 4, r.n_samples))
    assert (r.N, r.d) == (r.n_samples, r.n_params)

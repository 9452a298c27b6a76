"""ARX: exact recovery, consistency, MISO, bias under coloured noise, bad inputs."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import lfilter

from axlebox.errors import InputError, OrderError
from axlebox.process import arx

from ._systems import B_TRUE, F_TRUE, Record


def test_noise_free_recovery_is_exact() -> None:
    u = np.random.default_rng(0).standard_normal(300)
    y = lfilter(B_TRUE, F_TRUE, u)
    m = arx(y, u, 2, 2, 1, Ts=0.5)
    np.testing.assert_allclose(m.A, F_TRUE, atol=1e-10)
    np.testing.assert_allclose(m.B, B_TRUE, atol=1e-10)
    assert m.nk == 1 and m.Ts == 0.5 and m.structure == "arx"
    assert m.report is not None and m.report.fit == pytest.approx(100.0, abs=1e-6)
    assert m.report.termination == "closed form"


def test_consistent_under_white_equation_noise(arx_data: Record) -> None:
    m = arx(arx_data.y, arx_data.u, 2, 2, 1)
    theta_true = np.array([-1.5, 0.7, 1.0, 0.5])
    std = m.std()
    assert std is not None
    # within 4 standard deviations, and the standard deviations are small (consistency)
    assert np.all(np.abs(m.parameters() - theta_true) < 4 * std)
    assert np.all(std < 0.02)
    assert m.noise_variance == pytest.approx(0.09, rel=0.08)


def test_covariance_is_calibrated_over_realisations() -> None:
    from ._systems import simulate_arx

    est = np.array([arx(r.y, r.u, 2, 2, 1).parameters() for r in map(_rec, range(60))])
    m = arx(*_yu(simulate_arx(1000, seed=999)), 2, 2, 1)
    std = m.std()
    assert std is not None
    ratio = est.std(axis=0) / std
    assert np.all((ratio > 0.7) & (ratio < 1.4)), ratio


def _rec(seed: int) -> Record:
    from ._systems import simulate_arx

    return simulate_arx(1000, seed=seed)


def _yu(r: Record) -> tuple[np.ndarray, np.ndarray]:
    return r.y, r.u


def test_biased_under_coloured_output_noise(coloured_data: Record) -> None:
    m = arx(coloured_data.y, coloured_data.u, 2, 2, 1)
    # the a-parameters are pulled away from the truth by many standard deviations
    std = m.std()
    assert std is not None
    err = np.abs(m.A[1:] - F_TRUE[1:])
    assert np.max(err / std[:2]) > 8


def test_miso_recovers_both_inputs() -> None:
    rng = np.random.default_rng(3)
    u = rng.standard_normal((2000, 2))
    a = [1.0, -0.6]
    y = lfilter([0.0, 2.0], a, u[:, 0]) + lfilter([0.0, 0.0, 0.0, -1.0, 0.5], a, u[:, 1])
    y += lfilter([1.0], a, 0.05 * rng.standard_normal(2000))
    m = arx(y, u, 1, [1, 2], [1, 3])
    assert m.nk == (1, 3) and m.nb == (1, 2)
    np.testing.assert_allclose(m.A, a, atol=0.01)
    np.testing.assert_allclose(m.b_rows[0], [0.0, 2.0], atol=0.01)
    np.testing.assert_allclose(m.b_rows[1], [0.0, 0.0, 0.0, -1.0, 0.5], atol=0.01)


def test_direct_feedthrough_nk_zero() -> None:
    u = np.random.default_rng(4).standard_normal(200)
    y = lfilter([0.5, 0.2], [1.0, -0.3], u)
    m = arx(y, u, 1, 2, 0)
    np.testing.assert_allclose(m.B, [0.5, 0.2], atol=1e-10)


def test_input_not_mutated(arx_data: Record) -> None:
    y, u = arx_data.y.copy(), arx_data.u.copy()
    arx(y, u, 2, 2, 1)
    np.testing.assert_array_equal(y, arx_data.y)
    np.testing.assert_array_equal(u, arx_data.u)


_RNG = np.random.default_rng(7)
_U = _RNG.standard_normal(100)
_Y = _RNG.standard_normal(100)


def _with_nan(x: np.ndarray) -> np.ndarray:
    z = x.copy()
    z[17] = np.nan
    return z


BAD = [
    pytest.param(_Y, np.ones(100), (2, 2, 1), InputError, "is constant", id="constant-input"),
    pytest.param(_Y[:5], _U[:5], (2, 2, 1), OrderError, "needs more than", id="too-short"),
    pytest.param(
        _Y,
        np.column_stack([_U, _U]),
        (1, [1, 1], [1, 1]),
        OrderError,
        "rank deficient",
        id="collinear-inputs",
    ),
    pytest.param(
        _Y,
        np.sin(0.3 * np.arange(100)),
        (0, 4, 1),
        OrderError,
        "rank deficient",
        id="not-persistently-exciting",
    ),
    pytest.param(_with_nan(_Y), _U, (2, 2, 1), InputError, "non-finite.*index 17", id="nan-y"),
    pytest.param(_Y, _with_nan(_U), (2, 2, 1), InputError, "u contains", id="nan-u"),
    pytest.param(_Y[:, None], _U, (2, 2, 1), InputError, "y must be 1-D", id="y-2d"),
    pytest.param(_Y, _U[:90], (2, 2, 1), InputError, "must have 100 samples", id="length-mismatch"),
    pytest.param(_Y, _U[None, :], (2, 2, 1), InputError, "must have 100 samples", id="transposed"),
    pytest.param(_Y, _U, (-1, 2, 1), OrderError, "na must be an integer >= 0", id="negative-na"),
    pytest.param(_Y, _U, (2, 2.5, 1), OrderError, "nb must be an integer", id="float-nb"),
    pytest.param(_Y, _U, (2, [1, 2], 1), OrderError, "one entry per input", id="nb-per-input"),
    pytest.param(_Y, np.zeros(100), (0, 0, 0), OrderError, "at least one parameter", id="empty"),
]


@pytest.mark.parametrize(("y", "u", "orders", "err", "match"), BAD)
def test_bad_input_raises(
    y: np.ndarray, u: np.ndarray, orders: tuple, err: type, match: str
) -> None:
    with pytest.raises(err, match=match):
        arx(y, u, *orders)

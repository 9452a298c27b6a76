"""PEM family: consistency, poles/zeros, projection, real data, peer references, contract."""

from __future__ import annotations

import json
from collections.abc import Callable

import numpy as np
import pytest
from scipy.signal import lfilter

from axlebox.errors import InputError, OrderError
from axlebox.process import PolyModel, ararx, armax, arx, bj, iv4, oe, pem
from axlebox.process.sysid.criteria import fit_percent

from ._systems import B_TRUE, DATA, F_TRUE, Record

THETA_G = np.array([1.0, 0.5, -1.5, 0.7])  # b0, b1, f1, f2


def _g_params(m: PolyModel) -> np.ndarray:
    return np.concatenate([m.B[m.nk :], m.F[1:]])


def test_coloured_noise_arx_biased_oe_bj_consistent(coloured_data: Record) -> None:
    y, u = coloured_data.y, coloured_data.u
    m_arx = arx(y, u, 2, 2, 1)
    s_arx = m_arx.std()
    assert s_arx is not None
    assert np.max(np.abs(m_arx.A[1:] - F_TRUE[1:]) / s_arx[:2]) > 6  # biased
    for m in (oe(y, u, 2, 2, 1), bj(y, u, 2, 1, 1, 2, 1)):
        s = m.std()
        assert s is not None
        idx = np.r_[0:2, len(s) - 2 : len(s)]  # b then f in MATLAB order
        z = np.abs(_g_params(m) - THETA_G) / s[idx]
        assert np.all(z < 4), (m.structure, z)
    m_bj = bj(y, u, 2, 1, 1, 2, 1)
    np.testing.assert_allclose(m_bj.C, [1.0, 0.8], atol=0.05)
    np.testing.assert_allclose(m_bj.D, [1.0, -0.9], atol=0.03)
    assert m_bj.noise_variance == pytest.approx(1.0, rel=0.06)


def test_iv4_consistent_under_coloured_noise(coloured_data: Record) -> None:
    m = iv4(coloured_data.y, coloured_data.u, 2, 2, 1)
    np.testing.assert_allclose(m.A, F_TRUE, atol=0.03)
    np.testing.assert_allclose(m.B, B_TRUE, atol=0.05)


def test_recovered_poles_and_zeros(coloured_data: Record) -> None:
    m = bj(coloured_data.y, coloured_data.u, 2, 1, 1, 2, 1)
    true_p = np.sort_complex(np.roots(F_TRUE))
    np.testing.assert_allclose(np.sort_complex(m.poles("io")), true_p, atol=0.02)
    np.testing.assert_allclose(m.zeros(), [-0.5], atol=0.05)
    info = m.damp("io")
    p = true_p[0]
    np.testing.assert_allclose(info.wn[0], abs(np.log(p)), rtol=0.02)


def test_armax_recovers_and_reflects_a_nonminimum_phase_c() -> None:
    rng = np.random.default_rng(21)
    n = 3000
    u, e = rng.standard_normal(n), 0.5 * rng.standard_normal(n)
    # C = 1 + 2q⁻¹ has its root outside; spectrally it equals 2·(1 + 0.5q⁻¹)
    y = lfilter(B_TRUE, F_TRUE, u) + lfilter([1.0, 2.0], F_TRUE, e)
    m = armax(y, u, 2, 2, 1, 1)
    np.testing.assert_allclose(m.A, F_TRUE, atol=0.02)
    np.testing.assert_allclose(m.B, B_TRUE, atol=0.06)
    np.testing.assert_allclose(m.C, [1.0, 0.5], atol=0.05)
    assert np.all(np.abs(np.roots(m.C)) < 1)
    assert m.noise_variance == pytest.approx(1.0, rel=0.08)  # 4·0.25


def test_ararx_recovers() -> None:
    rng = np.random.default_rng(22)
    n = 3000
    u, e = rng.standard_normal(n), 0.3 * rng.standard_normal(n)
    d_true = [1.0, -0.7]
    y = lfilter(B_TRUE, F_TRUE, u) + lfilter([1.0], np.convolve(F_TRUE, d_true), e)
    m = ararx(y, u, 2, 2, 1, 1)
    np.testing.assert_allclose(m.A, F_TRUE, atol=0.02)
    np.testing.assert_allclose(m.D, d_true, atol=0.05)


def test_general_pem_all_polynomials() -> None:
    rng = np.random.default_rng(23)
    n = 4000
    u, e = rng.standard_normal(n), 0.3 * rng.standard_normal(n)
    a, f, c, d = [1.0, -0.5], [1.0, -0.8], [1.0, 0.4], [1.0, -0.6]
    y = lfilter([0.0, 1.0], np.convolve(a, f), u) + lfilter(c, np.convolve(a, d), e)
    m = pem(y, u, 1, 1, 1, 1, 1, 1)
    assert m.structure == "pem"
    np.testing.assert_allclose(np.sort(m.poles("io").real), [0.5, 0.8], atol=0.03)
    np.testing.assert_allclose(m.C, c, atol=0.06)
    np.testing.assert_allclose(m.D, d, atol=0.06)


def test_focus_simulation_fits_dynamics_first(coloured_data: Record) -> None:
    y, u = coloured_data.y, coloured_data.u
    m_sim = bj(y, u, 2, 1, 1, 2, 1, focus="simulation")
    m_oe = oe(y, u, 2, 2, 1)
    np.testing.assert_allclose(m_sim.B, m_oe.B, atol=1e-4)
    np.testing.assert_allclose(m_sim.F, m_oe.F, atol=1e-4)
    assert m_sim.report is not None and m_sim.report.focus == "simulation"
    np.testing.assert_allclose(m_sim.D, [1.0, -0.9], atol=0.03)


def test_miso_oe() -> None:
    rng = np.random.default_rng(24)
    n = 3000
    u = rng.standard_normal((n, 2))
    y = lfilter([0.0, 1.0], [1.0, -0.7], u[:, 0]) + lfilter([0.0, 0.0, 0.5], [1.0, 0.4], u[:, 1])
    y += 0.1 * rng.standard_normal(n)
    m = oe(y, u, [1, 1], [1, 1], [1, 2])
    np.testing.assert_allclose(m.f_rows[0], [1.0, -0.7], atol=0.01)
    np.testing.assert_allclose(m.f_rows[1], [1.0, 0.4], atol=0.02)
    np.testing.assert_allclose(m.b_rows[1], [0.0, 0.0, 0.5], atol=0.01)


def test_init_model_is_used_and_checked(coloured_data: Record) -> None:
    y, u = coloured_data.y, coloured_data.u
    m = oe(y, u, 2, 2, 1)
    again = oe(y, u, 2, 2, 1, init=m)
    assert again.report is not None and again.report.iterations <= 2
    with pytest.raises(OrderError, match="init model has orders"):
        oe(y, u, 3, 2, 1, init=m)


# ------------------------------------------------------------------ real data
def test_dryer_fourth_order_simulation_fit(dryer: tuple[np.ndarray, np.ndarray]) -> None:
    """DaISy dryer: the published 4th-order model (SLICOT IB01CD) simulates to about 89 %."""
    y, u = dryer
    m = oe(y, u, 4, 4, 2, Ts=0.08)
    assert m.report is not None
    assert 88.5 < m.report.fit < 90.5
    assert m.is_stable("io")
    # estimation on the first half, validation on the second (MATLAB dryer2 workflow)
    m_half = oe(y[:500], u[:500], 2, 2, 3, Ts=0.08)  # MATLAB tutorial orders
    yv, uv = y[500:] - y[500:].mean(), u[500:] - u[500:].mean()
    assert fit_percent(yv, m_half.simulate(uv)) > 89.0
    assert arx(y, u, 4, 4, 2).report.fit > 88.0  # type: ignore[union-attr]
    # with the initial state estimated, as the published state-space result (x0 estimated)
    m_est = oe(y, u, 4, 4, 2, Ts=0.08, initial="estimate")
    assert m_est.report is not None and m_est.report.fit > 89.0


def _stata() -> dict:
    path = DATA / "statsmodels-stata" / "stata_reference_values.json"
    if not path.exists():
        pytest.skip(f"reference data not found: {path}")
    return json.loads(path.read_text())


def _wpi_diff() -> np.ndarray:
    d = np.genfromtxt(DATA / "statsmodels-stata" / "wpi1.csv", delimiter=",", names=True)
    return np.diff(d["wpi"])


def test_stata_ar3_on_wpi() -> None:
    """AR(3) of D.wpi: conditional LS vs Stata's exact MLE agree to O(1/N)."""
    ref = _stata()["wpi1_ar3"]
    x = _wpi_diff()
    m = arx(x, np.zeros_like(x), 3, 0, 0)
    np.testing.assert_allclose(-m.A[1:], ref["params_ar"], atol=0.01)
    assert m.noise_variance == pytest.approx(ref["params_variance"][0], rel=0.05)


def test_stata_arma11_on_wpi() -> None:
    """ARIMA(1,1,1) of wpi as ARMAX(1,0,1) on the demeaned difference: Stata MLE ≈ our PEM."""
    ref = _stata()["wpi1_stationary"]
    x = _wpi_diff() - ref["params_mean"][0]
    m = armax(x, np.zeros_like(x), 1, 0, 1, 0)
    assert -m.A[1] == pytest.approx(ref["params_ar"][0], abs=0.01)
    assert m.C[1] == pytest.approx(ref["params_ma"][0], abs=0.015)
    assert m.noise_variance == pytest.approx(ref["params_variance"][0], rel=0.03)


# ------------------------------------------------------------------ contract
CALLS: list[tuple[str, Callable[..., PolyModel], tuple]] = [
    ("arx", arx, (2, 2, 1)),
    ("armax", armax, (2, 2, 1, 1)),
    ("oe", oe, (2, 2, 1)),
    ("bj", bj, (2, 1, 1, 2, 1)),
    ("ararx", ararx, (2, 2, 1, 1)),
    ("pem", pem, (2, 2, 1, 1, 0, 1)),
    ("iv4", iv4, (2, 2, 1)),
]


@pytest.mark.parametrize(("name", "fn", "orders"), CALLS, ids=[c[0] for c in CALLS])
def test_estimator_contract(name: str, fn: Callable[..., PolyModel], orders: tuple) -> None:
    rec_u = np.random.default_rng(30).standard_normal(600)
    y = lfilter(B_TRUE, F_TRUE, rec_u) + 0.1 * np.random.default_rng(31).standard_normal(600)
    m = fn(y, rec_u, *orders, Ts=0.25)
    assert isinstance(m, PolyModel)
    assert m.Ts == 0.25 and m.nk == 1
    for attr in ("A", "B", "C", "D", "F"):
        assert getattr(m, attr)[0] == (0.0 if attr == "B" else 1.0)
    r = m.report
    assert r is not None and r.method == name
    assert r.n_params == m.n_params
    assert r.fit > 90 and np.isfinite([r.loss, r.fpe, r.aic, r.aicc, r.bic]).all()
    assert r.termination in {
        "closed form",
        "tolerance",
        "small step",
        "max iterations",
        "no improvement",
    }
    if m.covariance is not None:
        assert m.covariance.shape == (m.n_params, m.n_params)
    PolyModel.from_dict(json.loads(json.dumps(m.to_dict())))


_U = np.random.default_rng(40).standard_normal(200)
_Y = lfilter(B_TRUE, F_TRUE, _U)


def _nan(x: np.ndarray) -> np.ndarray:
    z = x.copy()
    z[3] = np.nan
    return z


PEM_BAD = [
    pytest.param(oe, _Y, np.full(200, 2.0), (2, 2, 1), {}, InputError, "is constant", id="const"),
    pytest.param(
        bj, _Y[:20], _U[:20], (2, 1, 1, 2, 1), {}, OrderError, "needs at least", id="short"
    ),
    pytest.param(armax, _nan(_Y), _U, (2, 2, 1, 1), {}, InputError, "non-finite", id="nan"),
    pytest.param(oe, _Y, _U[:150], (2, 2, 1), {}, InputError, "200 samples", id="mismatch"),
    pytest.param(oe, _Y, _U, (2, 2, 1), {"focus": "sim"}, InputError, "focus must", id="focus"),
    pytest.param(
        oe, _Y, _U, (2, 2, 1), {"initial": "guess"}, InputError, "initial must", id="initial"
    ),
    pytest.param(oe, _Y, _U, (2, 2, 1), {"maxiter": -1}, InputError, "maxiter", id="maxiter"),
    pytest.param(bj, _Y, _U, (2, -1, 1, 2, 1), {}, OrderError, "nc must be", id="negative-nc"),
    pytest.param(pem, _Y, _U, (0, 0, 0, 0, 0, 1), {}, OrderError, "at least one", id="no-params"),
]


@pytest.mark.parametrize(("fn", "y", "u", "orders", "kw", "err", "match"), PEM_BAD)
def test_pem_bad_input(
    fn: Callable[..., PolyModel],
    y: np.ndarray,
    u: np.ndarray,
    orders: tuple,
    kw: dict,
    err: type,
    match: str,
) -> None:
    with pytest.raises(err, match=match):
        fn(y, u, *orders, **kw)

"""PolyModel: conventions, responses, poles/zeros, interop, JSON round trip."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.signal import dlti, freqz, lfilter

from axlebox.errors import ConfigError, InputError, OrderError
from axlebox.process import PolyModel

A = [1.0, -1.5, 0.7]
B = [0.0, 1.0, 0.5]


def _bj() -> PolyModel:
    return PolyModel(A=[1.0], B=B, C=[1.0, 0.3], D=[1.0, -0.6], F=A, Ts=0.01, structure="bj")


def test_orders_and_delay_from_leading_zeros() -> None:
    m = PolyModel(A=A, B=[0.0, 0.0, 2.0, 1.0])
    assert m.nk == 2
    assert m.orders == {"na": 2, "nb": 2, "nc": 0, "nd": 0, "nf": 0, "nk": 2}
    assert m.n_params == 4
    np.testing.assert_array_equal(m.parameters(), [-1.5, 0.7, 2.0, 1.0])


def test_simulate_matches_lfilter_and_noise_path() -> None:
    rng = np.random.default_rng(0)
    u, e = rng.standard_normal(200), rng.standard_normal(200)
    m = _bj()
    y = m.simulate(u, e)
    ref = lfilter(B, A, u) + lfilter([1.0, 0.3], [1.0, -0.6], e)
    np.testing.assert_allclose(y, ref, atol=1e-12)


def test_predict_one_step_is_y_minus_residuals() -> None:
    rng = np.random.default_rng(1)
    u, e = rng.standard_normal(300), rng.standard_normal(300)
    m = _bj()
    y = m.simulate(u, e)
    np.testing.assert_allclose(m.residuals(y, u), e, atol=1e-9)
    np.testing.assert_allclose(m.predict(y, u, 1), y - e, atol=1e-9)


def test_predict_long_horizon_tends_to_simulation() -> None:
    rng = np.random.default_rng(2)
    u, e = rng.standard_normal(400), rng.standard_normal(400)
    m = _bj()
    y = m.simulate(u, e)
    # noise model impulse response decays as 0.6^k: after 80 steps the prediction is G·u
    np.testing.assert_allclose(m.predict(y, u, 80)[100:], m.simulate(u)[100:], atol=1e-12)
    np.testing.assert_array_equal(m.predict(y, u, None), m.simulate(u))


def test_k_step_prediction_of_ar1_noise() -> None:
    # y = e/(1 − 0.9q⁻¹): ŷ(t|t−k) = 0.9^k·y(t−k)
    m = PolyModel(A=[1.0], B=[0.0], D=[1.0, -0.9])
    y = np.random.default_rng(3).standard_normal(50)
    u = np.zeros(50)
    yhat = m.predict(y, u, 3)
    np.testing.assert_allclose(yhat[3:], 0.9**3 * y[:-3], atol=1e-12)


def test_frequency_response_matches_scipy_freqz() -> None:
    m = _bj()
    w = np.linspace(0.1, np.pi / m.Ts, 50)
    fr = m.frequency_response(w)
    _, h = freqz(B, A, worN=w * m.Ts)
    np.testing.assert_allclose(fr.G[0], h, rtol=1e-10)
    _, hn = freqz([1.0, 0.3], [1.0, -0.6], worN=w * m.Ts)
    np.testing.assert_allclose(fr.H, hn, rtol=1e-10)


def test_poles_zeros_wn_zeta() -> None:
    wn, zeta, ts = 2 * np.pi * 5.0, 0.1, 0.01
    s = -zeta * wn + 1j * wn * np.sqrt(1 - zeta**2)
    z = np.exp(s * ts)
    a = np.real(np.poly([z, np.conj(z)]))
    m = PolyModel(A=a, B=[0.0, 1.0, -0.5], Ts=ts)
    info = m.damp("io")
    np.testing.assert_allclose(info.wn, [wn, wn], rtol=1e-9)
    np.testing.assert_allclose(info.zeta, [zeta, zeta], rtol=1e-9)
    np.testing.assert_allclose(info.frequency_hz, [5.0, 5.0], rtol=1e-9)
    np.testing.assert_allclose(m.zeros(), [0.5])
    assert m.is_stable()
    assert not PolyModel(A=[1.0, -1.1], B=[0.0, 1.0]).is_stable()
    # "all" adds the roots of D (and F)
    assert _bj().poles("all").size == 3
    assert _bj().poles("noise").size == 1


@pytest.mark.filterwarnings("ignore::scipy.signal.BadCoefficients")  # leading zero of B
def test_to_ba_and_control_agree_with_the_model() -> None:
    m = PolyModel(A=A, B=B, F=[1.0, -0.2], Ts=0.1)
    b, a = m.to_ba()
    assert b.size == a.size
    np.testing.assert_allclose(a, np.convolve(A, [1.0, -0.2]))
    u = np.random.default_rng(4).standard_normal(100)
    np.testing.assert_allclose(lfilter(b, a, u), m.simulate(u), atol=1e-12)
    _, yd = dlti(b, a, dt=0.1).output(u, t=np.arange(100) * 0.1)
    np.testing.assert_allclose(yd[:, 0], m.simulate(u), atol=1e-10)
    tf = m.to_control()
    assert tf.dt == 0.1
    np.testing.assert_allclose(
        np.sort_complex(tf.poles()), np.sort_complex(m.poles("io")), atol=1e-10
    )


def test_miso_padding_and_rows() -> None:
    m = PolyModel(A=[1.0, -0.5], B=[[0.0, 1.0], [0.0, 0.0, 2.0, 3.0]], nk=(1, 2))
    assert m.B.shape == (2, 4)
    assert m.nb == (1, 2)
    assert m.nk == (1, 2)
    assert m.orders["nb"] == [1, 2]
    u = np.random.default_rng(5).standard_normal((60, 2))
    ref = lfilter([0.0, 1.0], [1.0, -0.5], u[:, 0]) + lfilter([0, 0, 2.0, 3.0], [1, -0.5], u[:, 1])
    np.testing.assert_allclose(m.simulate(u), ref, atol=1e-12)
    assert m.to_control().ninputs == 2


def test_json_round_trip_keeps_everything(arx_data: object) -> None:
    from axlebox.process import bj

    rec = arx_data
    m = bj(rec.y, rec.u, 2, 1, 1, 2, 1, Ts=0.02)  # type: ignore[attr-defined]
    text = json.dumps(m.to_dict())
    back = PolyModel.from_dict(json.loads(text))
    for name in ("A", "B", "C", "D", "F"):
        np.testing.assert_array_equal(getattr(back, name), getattr(m, name))
    assert back.nk == m.nk and back.Ts == 0.02 and back.structure == "bj"
    assert back.report == m.report
    assert back.covariance is not None and m.covariance is not None
    np.testing.assert_array_equal(back.covariance, m.covariance)
    assert json.loads(text)["schema"] == "axlebox.polymodel/1"


def test_arrays_are_read_only_and_inputs_not_mutated() -> None:
    a = np.array(A)
    m = PolyModel(A=a, B=B)
    a[1] = 99.0
    assert m.A[1] == -1.5
    with pytest.raises(ValueError, match="read-only"):
        m.A[1] = 0.0


@pytest.mark.parametrize(
    ("kwargs", "err", "match"),
    [
        ({"A": [2.0, 1.0], "B": [1.0]}, OrderError, "A must be monic"),
        ({"A": [1.0], "B": [1.0, 2.0], "nk": 1}, OrderError, "must start with nk=1 zeros"),
        ({"A": [1.0], "B": [1.0], "F": [0.5, 1.0]}, OrderError, "F\\[0\\] must be monic"),
        ({"A": [1.0], "B": [[1.0], [1.0]], "nk": 0}, OrderError, "one entry per input"),
        ({"A": [1.0, np.nan], "B": [1.0]}, InputError, "non-finite"),
        ({"A": [1.0], "B": [1.0], "Ts": 0.0}, InputError, "Ts must be a positive"),
        ({"A": [1.0], "B": [1.0], "covariance": np.eye(3)}, InputError, "covariance must"),
    ],
)
def test_bad_construction(kwargs: dict, err: type, match: str) -> None:
    with pytest.raises(err, match=match):
        PolyModel(**kwargs)


def test_from_dict_rejects_foreign_documents() -> None:
    with pytest.raises(ConfigError, match="expected schema"):
        PolyModel.from_dict({"schema": "something/else"})
    d = PolyModel(A=A, B=B).to_dict()
    del d["A"]
    with pytest.raises(ConfigError, match="incomplete"):
        PolyModel.from_dict(d)


def test_simulate_rejects_wrong_input_count() -> None:
    m = PolyModel(A=A, B=B)
    with pytest.raises(InputError, match="1 input column"):
        m.simulate(np.zeros((10, 2)))
    with pytest.raises(InputError, match="horizon"):
        m.predict(np.zeros(10), np.zeros(10), 0)


def test_dynamics_for_inversion() -> None:
    m = PolyModel(A=A, B=[0.0, 0.0, 2.0, 1.0], F=[1.0, -0.2], Ts=0.1)
    dyn = m.dynamics()
    assert dyn.nk == 2 and dyn.Ts == 0.1
    np.testing.assert_array_equal(dyn.numerator_no_delay, [2.0, 1.0])
    np.testing.assert_allclose(dyn.denominator, np.convolve(A, [1.0, -0.2]))
    u = np.random.default_rng(6).standard_normal(50)
    np.testing.assert_allclose(lfilter(dyn.numerator, dyn.denominator, u), m.simulate(u))
    with pytest.raises(InputError, match="input must be"):
        m.dynamics(1)

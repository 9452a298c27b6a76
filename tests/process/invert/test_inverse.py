"""invert: identity, stability, reference filter, reflection, ZPETC, non-causal, DC zeros."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.signal import butter, freqz, sosfilt

from axlebox.errors import ConfigError, InputError
from axlebox.process.invert import (
    METHODS,
    Inverse,
    filter_like,
    invert,
    reconstruct,
    split_zeros,
)

from ._systems import B_DC, B_MIN, B_NMP, B_NMP_CPLX, FS, MODELS, A, simulate, smooth, white

W = np.linspace(0.0, np.pi, 257)


def _g(b: np.ndarray, a: np.ndarray = A) -> np.ndarray:
    return freqz(b, a, worN=W)[1]


@pytest.mark.parametrize("method", sorted(METHODS))
def test_inverse_of_minimum_phase_model_is_identity(method: str) -> None:
    u = white(3000, 0)
    inv = invert(B_MIN, A, method=method)
    u_hat = reconstruct(inv, simulate(B_MIN, u))
    assert inv.preview == 1 and inv.causal
    np.testing.assert_allclose(u_hat[:-1], u[:-1], atol=1e-10)


@pytest.mark.parametrize("name", ["nmp", "nmp_cplx"])
def test_noncausal_inversion_is_exact_on_non_minimum_phase_model(name: str) -> None:
    b = MODELS[name]
    u = white(4000, 1)
    inv = invert(b, A, method="noncausal")
    assert not inv.causal and inv.stable
    u_hat = reconstruct(inv, simulate(b, u))
    err = np.abs(u_hat - u)[200:-200]
    assert err.max() < 1e-8
    assert inv.preview == inv.nk + inv.unstable_zeros.size


@pytest.mark.parametrize("name", sorted(MODELS))
@pytest.mark.parametrize("method", ["reflect", "zpetc", "noncausal", "preview"])
def test_stabilised_inverse_is_stable(name: str, method: str) -> None:
    inv = invert(MODELS[name], A, method=method)
    assert inv.stable
    assert np.all(np.abs(np.roots(inv.a_inv)) < 1.0)
    assert np.all(np.abs(inv.poles) < 1.0)


def test_direct_refuses_non_minimum_phase() -> None:
    with pytest.raises(InputError, match=r"non-minimum-phase.*1\.358"):
        invert(B_NMP, A, method="direct")


@pytest.mark.parametrize("td", [0.0, 0.3, 0.8])
@pytest.mark.parametrize("b", [B_MIN, np.array([0.0, 0.0, 0.0, 2.0, 1.0])])
def test_reference_filter_has_unit_dc_gain_and_the_papers_form(td: float, b: np.ndarray) -> None:
    u = white(2000, 5)
    inv0 = invert(b, A, method="direct", td=td)
    # the reconstruction is exactly the reference filter applied to the input
    np.testing.assert_allclose(
        reconstruct(inv0, simulate(b, u))[:-5], filter_like(inv0, u)[:-5], atol=1e-9
    )
    inv = invert(b, A, method="direct", td=td)
    nk = inv.nk
    loop = _g(b) * inv.frequency_response(W / inv.ts)  # G·G* with the preview advanced
    gr = ((1.0 - td) / (1.0 - td * np.exp(-1j * W))) ** nk  # G_r·q^{nk}
    assert loop[0] == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(loop, gr, atol=1e-10)
    assert np.sum(np.isclose(inv.poles, td)) == (nk if td > 0 else 0)


@pytest.mark.parametrize("name", ["nmp", "nmp_cplx"])
def test_reflection_keeps_dc_gain_and_magnitude(name: str) -> None:
    b = MODELS[name]
    inv = invert(b, A, method="reflect")
    loop = _g(b) * inv.frequency_response(W / inv.ts)
    assert loop[0] == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(np.abs(loop), 1.0, atol=1e-10)  # reflection is an all-pass swap
    reflected = np.sort_complex(1.0 / np.conj(inv.handled))
    poles = inv.poles[np.isclose(np.abs(inv.poles)[:, None], np.abs(reflected)).any(axis=1)]
    np.testing.assert_allclose(np.sort_complex(poles), reflected, atol=1e-12)


def test_reflection_reconstructs_a_low_frequency_input() -> None:
    u = smooth(6000, 2, f_hz=2.0)
    y = simulate(B_NMP, u)
    aligned = invert(B_NMP, A, method="reflect")
    paper = invert(B_NMP, A, method="reflect", align=False)
    assert aligned.align == 7 and paper.align == 0 and aligned.preview == paper.preview + 7
    rho = np.corrcoef(u[:-10], reconstruct(aligned, y)[:-10])[0, 1]
    rho_paper = np.corrcoef(u[:-10], reconstruct(paper, y)[:-10])[0, 1]
    assert rho > 0.999 and 0.9 < rho_paper < 0.97


@pytest.mark.parametrize("name", ["nmp", "nmp_cplx"])
def test_zpetc_has_zero_phase_error(name: str) -> None:
    b = MODELS[name]
    inv = invert(b, A, method="zpetc")
    loop = _g(b) * inv.frequency_response(W / inv.ts)
    np.testing.assert_allclose(loop.imag, 0.0, atol=1e-9 * np.abs(loop).max())
    assert np.all(loop.real > 0.0)
    assert loop[0] == pytest.approx(1.0, abs=1e-12)
    # G·G* = B_u(q⁻¹)·B_u(q)/B_u(1)²
    bu = np.poly(inv.handled)
    mag = np.abs(np.polyval(bu[::-1], np.exp(-1j * W))) ** 2 / np.polyval(bu, 1.0).real ** 2
    np.testing.assert_allclose(loop.real, mag, rtol=1e-9)


def test_dc_zeros_are_replaced_by_a_highpass_without_drift() -> None:
    u = smooth(20000, 3, f_hz=20.0) + 5.0  # an offset: invisible in acceleration
    y = simulate(B_DC, u)
    inv = invert(B_DC, A, method="reflect", ts=1.0 / FS, highpass_hz=0.5)
    assert inv.dc_zeros.size == 2 and inv.highpass_order == 3 and inv.stable
    u_hat = reconstruct(inv, y, zero_phase=False)
    hp = inv.highpass_sos()
    assert hp is not None
    np.testing.assert_allclose(hp, butter(3, 0.5, btype="highpass", fs=FS, output="sos"))
    ref = sosfilt(hp, u)
    np.testing.assert_allclose(u_hat[:-1], ref[:-1], atol=1e-9 * np.std(ref))
    np.testing.assert_allclose(filter_like(inv, u, zero_phase=False), ref)
    # batch default: the high-pass's phase cancelled by a backward pass, as filter_like does
    zp = reconstruct(inv, y)
    np.testing.assert_allclose(zp[:-2000], filter_like(inv, u)[:-2000], atol=1e-6 * np.std(ref))
    # a sensor offset on y neither drifts nor leaks through the inverse
    drift = reconstruct(inv, np.full(20000, 1e-3), zero_phase=False)
    assert np.abs(drift[-2000:]).max() < 1e-9
    # with p = m the offset gives a bounded constant, not a drift
    flat = reconstruct(
        invert(B_DC, A, ts=1.0 / FS, highpass_hz=0.5, highpass_order=2),
        np.full(20000, 1e-3),
        zero_phase=False,
    )
    assert np.ptp(flat[-5000:]) < 1e-9 and np.isfinite(flat).all()


def test_higher_order_highpass_and_snapped_near_dc_zeros() -> None:
    near = np.convolve([0.0, 1.0], np.poly([0.9995 + 0.0003j, 0.9995 - 0.0003j]))
    inv = invert(near, A, ts=1.0 / FS, highpass_hz=0.3, highpass_order=4)
    assert inv.dc_zeros.size == 2 and inv.highpass_order == 4 and inv.stable
    assert np.sum(np.isclose(inv.zeros, 1.0)) == 2  # 4 high-pass zeros, 2 cancel integrators


def test_preview_inverse_is_the_identity_to_its_tolerance() -> None:
    inv = invert(B_NMP_CPLX, A, method="preview", preview_tol=1e-8)
    loop = _g(B_NMP_CPLX) * inv.frequency_response(W / inv.ts)
    np.testing.assert_allclose(loop, 1.0, atol=1e-6)
    info = inv.summary()
    assert info["causal"] and info["fir_taps"] == inv.fir.size and info["unstable_zeros"] == 2
    assert json.loads(json.dumps(info)) == info


def test_preview_refuses_zeros_too_near_the_circle() -> None:
    b = np.array([0.0, 1.0, -1.001])
    with pytest.raises(InputError, match=r"too close to the unit circle.*max_preview = 256"):
        invert(b, A, method="preview")
    inv = invert(b, A, method="preview", max_preview=20000, preview_tol=1e-3)
    assert inv.preview > 256 and inv.stable


def test_dc_zero_without_highpass_is_refused() -> None:
    with pytest.raises(InputError, match=r"2 zero\(s\) at z = 1.*highpass_hz"):
        invert(B_DC, A)


def test_nyquist_zero_is_dropped_or_mirrored() -> None:
    b = np.convolve([0.0, 1.0, 1.0], [1.0, -0.2])  # zero at z = −1 (on the circle)
    split = split_zeros(b)
    assert split.circle.size == 1 and split.circle[0] == pytest.approx(-1.0)
    for method in ("reflect", "noncausal", "direct"):
        inv = invert(b, A, method=method)
        loop = _g(b) * inv.frequency_response(W / inv.ts)
        assert inv.stable and loop[0] == pytest.approx(1.0)
    z = invert(b, A, method="zpetc")
    loop = _g(b) * z.frequency_response(W / z.ts)
    np.testing.assert_allclose(loop.imag, 0.0, atol=1e-9)


@pytest.mark.parametrize("method", sorted(METHODS))
def test_json_round_trip(method: str) -> None:
    b = B_MIN if method == "direct" else B_NMP_CPLX
    inv = invert(b, A, method=method, td=0.2)
    back = Inverse.from_dict(json.loads(json.dumps(inv.to_dict())))
    y = simulate(b, white(500, 4))
    np.testing.assert_array_equal(reconstruct(back, y), reconstruct(inv, y))
    assert back.method == method and back.preview == inv.preview
    np.testing.assert_array_equal(back.handled, inv.handled)


def test_from_dict_rejects_bad_entries() -> None:
    good = invert(B_MIN, A).to_dict()
    with pytest.raises(ConfigError, match="schema"):
        Inverse.from_dict({**good, "schema": "other/1"})
    with pytest.raises(ConfigError, match="method 'magic' unknown"):
        Inverse.from_dict({**good, "method": "magic"})
    bad = dict(good)
    del bad["sos"]
    with pytest.raises(ConfigError, match="invalid"):
        Inverse.from_dict(bad)


def test_inputs_are_not_mutated_and_result_is_read_only() -> None:
    b, a = B_NMP.copy(), (2.0 * A).copy()
    inv = invert(b, a, method="reflect")
    np.testing.assert_array_equal(b, B_NMP)
    np.testing.assert_array_equal(a, 2.0 * A)
    np.testing.assert_array_equal(inv.a, A)  # normalised to monic
    with pytest.raises(ValueError, match="read-only"):
        inv.b_inv[0] = 0.0

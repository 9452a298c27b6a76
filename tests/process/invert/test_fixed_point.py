"""Q15/Q31 export: exact integer emulation, measured error within the stated bound."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import lfilter

from axlebox.errors import InputError
from axlebox.process.invert import (
    fixed_point_filter,
    invert,
    quantization_error,
    quantize_sos,
)

from ._systems import B_DC, B_MIN, B_NMP_CPLX, FS, A, smooth

CASES = {
    "min": (B_MIN, {}),
    "nmp-reflect": (B_NMP_CPLX, {}),
    "dc-highpass": (B_DC, {"ts": 1.0 / FS, "highpass_hz": 0.5}),
}


def _case(name: str) -> tuple[np.ndarray, np.ndarray]:
    b, kw = CASES[name]
    inv = invert(b, A, **kw)
    return inv.sos, lfilter(b, A, smooth(20000, 40, f_hz=20.0))


def _reference(fx, x_int: np.ndarray) -> list[int]:
    """Direct form I in Python integers (unbounded), round half to even, saturating."""
    hi, lo = 2 ** (fx.word - 1) - 1, -(2 ** (fx.word - 1))
    sig = [int(v) for v in x_int]
    for c, f in zip(fx.coef.tolist(), fx.frac.tolist(), strict=True):
        x1 = x2 = y1 = y2 = 0
        out = []
        for v in sig:
            acc = c[0] * v + c[1] * x1 + c[2] * x2 - c[4] * y1 - c[5] * y2
            q, rem = divmod(acc, 2**f)
            half = 2 ** (f - 1)
            if rem > half or (rem == half and q % 2):
                q += 1
            q = min(max(q, lo), hi)
            x2, x1, y2, y1 = x1, v, y1, q
            out.append(q)
        sig = out
    return sig


@pytest.mark.parametrize("fmt", ["q15", "q31"])
@pytest.mark.parametrize("name", sorted(CASES))
def test_integer_emulation_is_exact(fmt: str, name: str) -> None:
    sos, y = _case(name)
    fx = quantize_sos(sos, fmt=fmt, x_ref=y)
    x = y[:400]
    out, sat = fixed_point_filter(fx, x)
    x_int = np.rint(x / fx.input_lsb).astype(np.int64)
    expect = np.array(_reference(fx, x_int), dtype=np.float64) * fx.output_lsb
    np.testing.assert_array_equal(out, expect)
    assert sat == 0


@pytest.mark.parametrize("fmt", ["q15", "q31"])
@pytest.mark.parametrize("name", sorted(CASES))
def test_measured_error_is_within_the_stated_bound(fmt: str, name: str) -> None:
    sos, y = _case(name)
    fx = quantize_sos(sos, fmt=fmt, x_ref=y)
    rep = quantization_error(fx, sos, y)
    assert rep.saturations == 0 and rep.within_bound
    # the roundoff model is not vacuous: the measured error is of its size
    assert rep.rms_error >= 0.3 * rep.roundoff_rms
    assert rep.snr_db > (20.0 if fmt == "q15" else 110.0)


def test_q31_is_far_better_than_q15_and_coefficients_fit_their_words() -> None:
    sos, y = _case("nmp-reflect")
    r15 = quantization_error(quantize_sos(sos, fmt="q15", x_ref=y), sos, y)
    r31 = quantization_error(quantize_sos(sos, fmt="q31", x_ref=y), sos, y)
    assert r31.snr_db - r15.snr_db > 80.0
    for fmt, word in (("q15", 16), ("q31", 32)):
        fx = quantize_sos(sos, fmt=fmt, x_ref=y)
        assert np.all(np.abs(fx.coef) < 2 ** (word - 1))
        assert np.all(fx.coef[:, 3] == 2**fx.frac)
        assert fx.to_dict()["coef"] == fx.coef.tolist()


def test_saturation_is_counted() -> None:
    sos, y = _case("min")
    fx = quantize_sos(sos, fmt="q15", x_ref=y, headroom=1.0)
    _, sat = fixed_point_filter(fx, 8.0 * y)
    assert sat > 0
    assert not quantization_error(fx, sos, 8.0 * y).within_bound


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"sos": np.zeros((1, 5))}, r"shape \(n_sections, 6\)"),
        ({"sos": [[1.0, 0, 0, 2.0, 0, 0]]}, "a0 = 1"),
        ({"fmt": "q7"}, "unknown fixed-point format 'q7'"),
        ({"x_ref": np.zeros(10)}, "all zeros"),
        ({"headroom": 0.5}, "headroom"),
        ({"sos": [[1.0, 0, 0, 1.0, 1e6, 0]], "x_ref": [1.0, 0.0]}, "too large for q15"),
    ],
)
def test_bad_quantisation_inputs(kwargs: dict, match: str) -> None:
    args = {"sos": [[1.0, 0.5, 0.0, 1.0, -0.5, 0.0]], "fmt": "q15", "x_ref": [1.0, -1.0]}
    args.update(kwargs)
    sos = args.pop("sos")
    with pytest.raises(InputError, match=match):
        quantize_sos(sos, **args)

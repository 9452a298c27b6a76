r"""Second-order sections in Q15/Q31 fixed point for a DSP, with the measured error.

**Format.** Signals between sections are ``W``-bit integers (``W = 16`` for Q15, 32 for
Q31) standing for ``v = V·2^{E_s}/2^{W-1}``: each stage ``s`` (0 = input) has its own
power-of-two range ``2^{E_s}``, chosen from the peak of a reference record times a
``headroom``. Section ``s`` then has the coefficients

.. math::

    b'_{s} = b_s\,2^{E_{s-1} - E_s}, \qquad a_s \ \text{unchanged},

stored as ``W``-bit integers with ``F_s`` fractional bits, ``F_s = W - 1 - ⌈\log_2 \max|c|⌉``
(``a_1`` up to 2 needs one integer bit). Each section runs in direct form I,

.. math::

    V_s(t) = \mathrm{sat}_W\Big(\big[\textstyle\sum_k B_k V_{s-1}(t-k)
             - \sum_{k\ge1} A_k V_s(t-k)\big] \gg F_s\Big).

Both formats sum the products exactly (a wide accumulator; for Q31 the 32×32-bit products
are summed exactly by splitting each coefficient in 16-bit halves) and round once per
section, half to even (convergent rounding). Round-half-up would be biased here: scaled
coefficients are often powers of two, products land on exact halves, and a bias of a quarter
LSB per sample in front of a near-integrator (the high-pass of a displacement inverse, DC gain
~10³) becomes a visible offset. Integer arithmetic is emulated exactly (int64, numba).

**Error and its bound.** The error against the float filter has two parts: the coefficient
rounding (deterministic: the float filter with the quantised coefficients, :attr:`sos_q`,
against the original) and the signal roundoff, modelled as white noise of variance
``q_s²/12`` (``q_s = 2^{E_s - W + 1}``, one rounding per sample) injected at each
section output and filtered by ``1/A_s`` and the sections after it (noise gain ``g_s = Σh²``),
plus the input quantisation through the whole cascade:

.. math::

    \sigma_{ro}^2 = \frac{q_0^2}{12}\,g_0 + \sum_s \frac{q_s^2}{12}\,g_s,
    \qquad \text{bound: } \mathrm{rms}(e) \le \mathrm{rms}(e_{coef}) + 3\,\sigma_{ro}.

Saturations (overflow) void the bound; :class:`QuantizationReport` counts them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.signal import sosfilt

from axlebox.errors import InputError
from axlebox.process.arrays import FloatArray, as_signal

__all__ = [
    "FORMATS",
    "FixedPointSOS",
    "QuantizationReport",
    "fixed_point_filter",
    "quantization_error",
    "quantize_sos",
]

IntArray = NDArray[np.int64]

#: Word length in bits and the coefficient split (bits) of the exact accumulation, by name.
FORMATS: dict[str, tuple[int, int]] = {"q15": (16, 0), "q31": (32, 16)}


@dataclass(frozen=True)
class FixedPointSOS:
    """A cascade of biquads in fixed point.

    Attributes
    ----------
    fmt : str
        ``"q15"`` or ``"q31"``.
    word : int
        Word length in bits.
    coef : ndarray of int64, shape (n_sections, 6)
        ``[B0, B1, B2, A0, A1, A2]`` with ``F_s`` fractional bits (``A0 = 2^{F_s}``).
    frac : ndarray of int64, shape (n_sections,)
        Fractional bits ``F_s`` of each section's coefficients.
    exps : ndarray of int64, shape (n_sections + 1,)
        Range exponents ``E_s`` of the input (``s = 0``) and of each section's output.
    sos_q : ndarray, shape (n_sections, 6)
        The quantised filter as float sections in the original scaling.
    """

    fmt: str
    word: int
    coef: IntArray
    frac: IntArray
    exps: IntArray
    sos_q: FloatArray

    @property
    def input_lsb(self) -> float:
        """Value of one input LSB, ``2^{E_0 - W + 1}``."""
        return math.ldexp(1.0, int(self.exps[0]) - self.word + 1)

    @property
    def output_lsb(self) -> float:
        """Value of one output LSB."""
        return math.ldexp(1.0, int(self.exps[-1]) - self.word + 1)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (integers) for the model file / DSP code generator."""
        return {
            "fmt": self.fmt,
            "word": self.word,
            "coef": self.coef.tolist(),
            "frac": self.frac.tolist(),
            "exps": self.exps.tolist(),
        }


def quantize_sos(
    sos: ArrayLike, *, fmt: str = "q15", x_ref: ArrayLike, headroom: float = 4.0
) -> FixedPointSOS:
    """Quantise second-order sections to Q15/Q31 with per-stage power-of-two scaling.

    Parameters
    ----------
    sos : array_like, shape (n_sections, 6)
        Float sections (scipy layout, ``a0 = 1``), e.g. :attr:`Inverse.sos`.
    fmt : {"q15", "q31"}
        Fixed-point format.
    x_ref : array_like, shape (n_samples,)
        A representative input record: the stage ranges come from its peaks.
    headroom : float
        Factor (≥ 1) between those peaks and full scale.
    """
    if fmt not in FORMATS:
        raise InputError(f"unknown fixed-point format {fmt!r}; expected one of {sorted(FORMATS)}")
    s = _as_sos(sos)
    x = as_signal(x_ref, "x_ref", min_len=2)
    room = float(headroom)
    if not np.isfinite(room) or room < 1.0:
        raise InputError(f"headroom must be ≥ 1, got {headroom!r}")
    word, split = FORMATS[fmt]
    peaks = [float(np.max(np.abs(x)))]
    v = x
    for sec in s:
        v = sosfilt(sec[None, :], v)
        peaks.append(float(np.max(np.abs(v))))
    if peaks[0] == 0.0:
        raise InputError("x_ref is all zeros: it cannot set the signal ranges")
    tiny = np.finfo(np.float64).tiny
    exps = np.array([math.ceil(math.log2(max(p * room, tiny))) for p in peaks], dtype=np.int64)
    coef = np.zeros((s.shape[0], 6), dtype=np.int64)
    frac = np.zeros(s.shape[0], dtype=np.int64)
    sos_q = np.zeros_like(s)
    for i, sec in enumerate(s):
        scale = math.ldexp(1.0, int(exps[i] - exps[i + 1]))
        c = np.concatenate([sec[:3] * scale, sec[3:]])
        top = float(np.max(np.abs(c)))
        int_bits = max(0, math.floor(math.log2(top)) + 1) if top > 0 else 0
        f = word - 1 - int_bits
        if f < max(split, 1):
            raise InputError(
                f"section {i} has a coefficient {top:.3g} too large for {fmt} "
                f"(needs {int_bits} integer bits of {word - 1})"
            )
        ci = np.rint(np.ldexp(c, f)).astype(np.int64)
        coef[i], frac[i] = ci, f
        back = np.ldexp(ci.astype(np.float64), -f)
        sos_q[i] = np.concatenate([back[:3] / scale, back[3:]])
    for arr in (coef, frac, exps, sos_q):
        arr.flags.writeable = False
    return FixedPointSOS(fmt, word, coef, frac, exps, sos_q)


def _as_sos(sos: ArrayLike) -> FloatArray:
    s = np.array(sos, dtype=np.float64, copy=True)
    if s.ndim != 2 or s.shape[1] != 6 or s.shape[0] == 0:
        raise InputError(f"sos must have shape (n_sections, 6), got {s.shape}")
    if not np.all(np.isfinite(s)) or np.any(s[:, 3] != 1.0):
        raise InputError("sos must be finite with a0 = 1 in every section")
    return s


@numba.njit(cache=True)
def _run(
    coef: IntArray, frac: IntArray, x: IntArray, word: int, split: int
) -> tuple[IntArray, int]:  # pragma: no cover
    n_sec = coef.shape[0]
    hi = (np.int64(1) << (word - 1)) - 1
    lo = -(np.int64(1) << (word - 1))
    mask = (np.int64(1) << split) - 1
    state = np.zeros((n_sec, 4), dtype=np.int64)  # x1, x2, y1, y2 per section
    taps = np.zeros(5, dtype=np.int64)
    out = np.empty(x.shape[0], dtype=np.int64)
    sat = 0
    for t in range(x.shape[0]):
        v = x[t]
        for s in range(n_sec):
            c = coef[s]
            st = state[s]
            taps[0] = v
            taps[1] = st[0]
            taps[2] = st[1]
            taps[3] = -st[2]
            taps[4] = -st[3]
            # exact Σ c·v as H·2^split + r with 0 ≤ r < 2^split (coefficients split in halves)
            acc_hi = np.int64(0)
            acc_lo = np.int64(0)
            for k in range(5):
                ck = c[k] if k < 3 else c[k + 1]
                acc_hi += (ck >> split) * taps[k]
                acc_lo += (ck & mask) * taps[k]
            big = acc_hi + (acc_lo >> split)
            r = acc_lo & mask
            g = frac[s] - split
            q = big >> g
            rem = ((big & ((np.int64(1) << g) - 1)) << split) + r
            half = np.int64(1) << (frac[s] - 1)
            if rem > half or (rem == half and (q & 1) == 1):
                q += 1  # round half to even: no bias in front of near-integrators
            if q > hi:
                q = hi
                sat += 1
            elif q < lo:
                q = lo
                sat += 1
            st[1] = st[0]
            st[0] = v
            st[3] = st[2]
            st[2] = q
            v = q
        out[t] = v
    return out, sat


def fixed_point_filter(fx: FixedPointSOS, x: ArrayLike) -> tuple[FloatArray, int]:
    """Run the fixed-point cascade on ``x`` (floats in, floats out) with exact integer math.

    Returns
    -------
    y : ndarray
        Output, the integers scaled by :attr:`FixedPointSOS.output_lsb`.
    saturations : int
        How many times a section output saturated (input saturations included).
    """
    xx = as_signal(x, "x")
    word, split = FORMATS[fx.fmt]
    hi = (1 << (word - 1)) - 1
    xi = np.rint(xx / fx.input_lsb)
    n_in = int(np.count_nonzero(np.abs(xi) > hi))
    xi = np.clip(xi, -hi - 1, hi).astype(np.int64)
    yi, sat = _run(np.array(fx.coef), np.array(fx.frac), xi, word, split)
    return yi.astype(np.float64) * fx.output_lsb, int(sat) + n_in


@dataclass(frozen=True)
class QuantizationReport:
    """Measured fixed-point error against the float filter, and its stated bound.

    Attributes
    ----------
    fmt : str
        Format.
    rms_error, max_error : float
        Of ``y_fixed − y_float`` (in output units).
    rms_signal : float
        RMS of the float output.
    snr_db : float
        ``20·log10(rms_signal/rms_error)``.
    coef_rms_error : float
        The part due to coefficient rounding alone.
    roundoff_rms : float
        Predicted roundoff RMS ``σ_ro`` (module docstring).
    bound : float
        ``coef_rms_error + 3·σ_ro``.
    saturations : int
        Saturation events (0 for the bound to hold).
    """

    fmt: str
    rms_error: float
    max_error: float
    rms_signal: float
    snr_db: float
    coef_rms_error: float
    roundoff_rms: float
    bound: float
    saturations: int

    @property
    def within_bound(self) -> bool:
        """Whether the measured RMS error is within the bound, with no saturation."""
        return self.saturations == 0 and self.rms_error <= self.bound


def _noise_gain(sections: FloatArray, n: int) -> float:
    imp = np.zeros(n)
    imp[0] = 1.0
    h = sosfilt(sections, imp) if sections.shape[0] else imp
    return float(np.sum(h**2))


def quantization_error(
    fx: FixedPointSOS, sos: ArrayLike, x: ArrayLike, *, n_impulse: int = 1 << 15
) -> QuantizationReport:
    """Run ``x`` through the float and the fixed-point filter and compare.

    Parameters
    ----------
    fx : FixedPointSOS
        The quantised filter (from :func:`quantize_sos` of ``sos``).
    sos : array_like
        The float sections.
    x : array_like, shape (n_samples,)
        Test input.
    n_impulse : int
        Impulse-response length for the noise gains.
    """
    s = _as_sos(sos)
    if s.shape != fx.sos_q.shape:
        raise InputError(f"sos has shape {s.shape} but the fixed-point filter {fx.sos_q.shape}")
    xx = as_signal(x, "x")
    y = sosfilt(s, xx)
    yq = sosfilt(np.array(fx.sos_q), xx)
    yf, sat = fixed_point_filter(fx, xx)
    err = yf - y
    word = fx.word
    n_r = 1  # one rounding per section output (exact accumulation)
    var = fx.input_lsb**2 / 12.0 * _noise_gain(np.array(fx.sos_q), n_impulse)
    for i in range(fx.sos_q.shape[0]):
        q = math.ldexp(1.0, int(fx.exps[i + 1]) - word + 1)
        feedback = np.array([[1.0, 0.0, 0.0, *fx.sos_q[i, 3:]]])
        rest = np.vstack([feedback, fx.sos_q[i + 1 :]])
        var += n_r * q**2 / 12.0 * _noise_gain(rest, n_impulse)
    rms = float(np.sqrt(np.mean(err**2)))
    rms_sig = float(np.sqrt(np.mean(y**2)))
    coef_rms = float(np.sqrt(np.mean((yq - y) ** 2)))
    sigma = math.sqrt(var)
    snr = 20.0 * math.log10(rms_sig / rms) if rms > 0 and rms_sig > 0 else math.inf
    return QuantizationReport(
        fx.fmt,
        rms,
        float(np.max(np.abs(err))),
        rms_sig,
        snr,
        coef_rms,
        sigma,
        coef_rms + 3.0 * sigma,
        sat,
    )

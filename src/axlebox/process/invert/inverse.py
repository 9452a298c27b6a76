r"""Inverse of a discrete SISO direct model, stabilised four ways.

The direct model is ``G = b/a`` with polynomials in q⁻¹ (MATLAB ``idpoly`` / scipy
``(b, a)``); ``b`` carries ``nk`` leading zeros. Factorised,

.. math::

    G(q^{-1}) = q^{-n_k}\,k_b\,\frac{\prod_i (1 - z_i q^{-1})}{\prod_j (1 - p_j q^{-1})},

and the exact inverse ``G* = 1/G`` turns zeros ``z_i`` into poles. The pure delay becomes an
advance of ``nk`` samples: the paper's reference filter (its eq. 2–3)

.. math::

    G_r(z) = \left(\frac{1 - T_d}{z - T_d}\right)^{n_A - n_B}
           = q^{-n_k}\left(\frac{1 - T_d}{1 - T_d q^{-1}}\right)^{n_k},
    \qquad G_r(1) = 1,

makes ``G* = G_r/G`` causal (``nA − nB = nk`` for a model in q⁻¹). Its delay ``nk`` is the
**preview**: the causal filter gives ``u(t − preview)``, and :func:`reconstruct` shifts it back.
``Td`` sets a low-pass of unit DC gain on the reconstructed input.

Zeros are sorted (``uc_tol`` is the band ``||z| − 1| ≤ uc_tol`` counted as "on the circle"):

* **stable** ``|z| < 1``: inverted as they are;
* **at DC** (``z`` near 1, e.g. the displacement → acceleration double zero): replaced by a
  Butterworth high-pass at ``highpass_hz``; the high-pass's zeros at ``z = 1`` cancel the
  inverse's integrators exactly, so the inverse is a stable *leaky* integrator and the
  reconstruction is the high-passed input, with no drift. A zero counts as "at DC" when its
  continuous-time equivalent frequency ``|ln z|·fs/(2π)`` is below the cut-off; a zero at
  ``z = 1`` without a cut-off is an error (the inverse would drift without bound);
* **unstable** ``|z| > 1`` and **on the circle** elsewhere: handled by the method.

Methods (:data:`METHODS`):

``"reflect"`` (the paper)
    each unstable zero moves to ``1/z̄`` with the factor scaled to keep its DC gain,
    ``(1 - z q^{-1}) \to \frac{1 - z}{1 - 1/\bar z}(1 - q^{-1}/\bar z)``. The magnitude response
    is kept exactly (the swap is an all-pass), the phase is not: the all-pass delays the
    reconstruction by its DC group delay
    ``τ = Σ Re(r/(1 − r)) − Re(z/(1 − z))`` samples (``r = 1/z̄``; 6.6 samples for one zero at
    1.36). With ``align=True`` (default, beyond the paper) ``round(τ)`` is added to the preview,
    which lifts the correlation of a 2 Hz input at 150 Hz from 0.95 to 0.9998;
    ``align=False`` is the paper's filter.
``"zpetc"`` (Tomizuka 1987)
    ``B = B_s B_u``; the inverse uses ``B_u^*(q^{-1}) / B_u(1)^2`` with ``B_u^*`` the reversed
    polynomial, so ``G·G*·q^{preview} = B_u(q^{-1}) B_u(q) / B_u(1)^2``: real, zero phase, unit
    DC gain. Adds ``deg B_u`` samples of preview.
``"noncausal"`` (Devasia, Chen & Paden 1996, discrete form)
    ``1/(1 - z q^{-1}) = -z^{-1} q / (1 - z^{-1} q)``: the unstable part runs backwards in
    time, stably. Exact on a batch record up to edge transients; not streamable.
``"preview"`` (beyond the paper: the non-causal inverse, streamable)
    the backward part's impulse response ``1/A_{anti}(q) = \sum_k h_k q^k`` truncated at
    ``N`` where ``|h_k| ≤ preview_tol·max|h|`` beyond: a causal FIR ``F = [h_N, ..., h_0]``
    run before the sections, and ``N`` more samples of preview. Exact to ``preview_tol``,
    no phase or gain error, at the price of latency (``N ≈ ln(tol)/ln(1/|z|)``: 62 samples
    for ``|z| = 1.25`` and tol 1e-6) and an ``N``-tap FIR.
``"direct"``
    ``G_r/G`` as is; refuses unstable zeros.

Zeros on the circle away from DC (e.g. a Nyquist zero at ``z = −1``) cannot be inverted: for
``reflect``, ``noncausal`` and ``direct`` their factor is replaced by its DC value (the inverse
does not amplify where the model is blind); ``zpetc`` puts them into ``B_u``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy.signal import butter, freqz, lfilter, zpk2sos

from axlebox.errors import ConfigError, InputError
from axlebox.process.arrays import ComplexArray, FloatArray, positive
from axlebox.process.invert.polynomials import as_model

__all__ = ["METHODS", "SCHEMA", "Inverse", "invert", "split_zeros"]

#: JSON schema tag written by :meth:`Inverse.to_dict`.
SCHEMA = "axlebox.inverse/1"

#: Default ``Td`` of the reference filter: 0, i.e. ``G_r = q^{-nk}``, a pure delay that
#: :func:`~axlebox.process.invert.apply.reconstruct` compensates exactly, so the inverse is
#: exact in the whole band. Raise ``td`` (0 < Td < 1) only to low-pass noisy data: the pole at
#: ``Td`` gives unit DC gain and, per factor, a −3 dB point near ``fs·(1 − Td)/(2π·√Td)``.
DEFAULT_TD = 0.0

#: Default width of the unit-circle band, ``||z| − 1| ≤ uc_tol``: wide enough for the
#: ~√eps splitting np.roots gives a double zero, and at 150 Hz a bandwidth of 2.4 mHz.
DEFAULT_UC_TOL = 1e-4


@dataclass(frozen=True)
class ZeroSplit:
    """Zeros of ``b`` sorted by how an inverse must treat them.

    Attributes
    ----------
    stable : ndarray of complex
        ``|z| < 1 − uc_tol``, not at DC: become poles of the inverse.
    unstable : ndarray of complex
        ``|z| > 1 + uc_tol``, not at DC: reflected, mirrored or run backwards.
    circle : ndarray of complex
        On the unit circle (within ``uc_tol``), away from DC.
    dc : ndarray of complex
        At or near ``z = 1``: replaced by the high-pass.
    """

    stable: ComplexArray
    unstable: ComplexArray
    circle: ComplexArray
    dc: ComplexArray


def split_zeros(
    b: ArrayLike,
    *,
    ts: float = 1.0,
    highpass_hz: float | None = None,
    uc_tol: float = DEFAULT_UC_TOL,
) -> ZeroSplit:
    """Sort the zeros of ``b`` (in q⁻¹, leading zeros = delay) for inversion.

    A zero is "at DC" when ``|z − 1| ≤ uc_tol`` or, given a high-pass cut-off ``f_c``, when
    its continuous-time equivalent frequency ``|ln z|/(2π·Ts)`` is below ``f_c`` (the
    high-pass removes that band anyway).

    Parameters
    ----------
    b : array_like
        Numerator in q⁻¹.
    ts : float
        Sample time in s.
    highpass_hz : float, optional
        The inverse's high-pass cut-off ``f_c``.
    uc_tol : float
        Width of the unit-circle band.
    """
    bb, _, nk = as_model(b, [1.0])
    tol = float(uc_tol)
    if not np.isfinite(tol) or tol < 0.0:
        raise InputError(f"uc_tol must be a finite number ≥ 0, got {uc_tol!r}")
    zeros = np.roots(bb[nk:]).astype(np.complex128)
    mag = np.abs(zeros)
    at_dc = np.abs(zeros - 1.0) <= tol
    if highpass_hz is not None:
        fc = positive(highpass_hz, "highpass_hz")
        with np.errstate(divide="ignore"):
            f_eq = np.abs(np.log(zeros.astype(np.complex128))) / (2.0 * math.pi * ts)
        at_dc |= f_eq < fc
    on_circle = (np.abs(mag - 1.0) <= tol) & ~at_dc
    unstable = (mag > 1.0 + tol) & ~at_dc
    stable = ~(at_dc | on_circle | unstable)
    return ZeroSplit(zeros[stable], zeros[unstable], zeros[on_circle], zeros[at_dc])


@dataclass
class _Plan:
    """What a method does with the unstable and on-circle zeros (factor form)."""

    poles: list[complex] = field(default_factory=list)
    zeros: list[complex] = field(default_factory=list)
    anti: list[complex] = field(default_factory=list)
    gain: complex = 1.0 + 0.0j
    preview: int = 0
    handled: list[complex] = field(default_factory=list)
    lag: float = 0.0  # DC group delay in samples the method leaves in G·G*
    fir: FloatArray = field(default_factory=lambda: np.ones(1))  # causal FIR before the SOS


@dataclass(frozen=True)
class _Options:
    """Method options that only some methods read."""

    preview_tol: float = 1e-6
    max_preview: int = 256


def _drop_circle(plan: _Plan, circle: ComplexArray) -> None:
    # the factor (1 − z q⁻¹) with |z| = 1 cannot be inverted: keep only its DC value
    for z in circle:
        plan.gain /= 1.0 - z


def _reflect(unstable: ComplexArray, circle: ComplexArray, opts: _Options) -> _Plan:
    plan = _Plan()
    for z in unstable:
        r = 1.0 / np.conj(z)
        plan.poles.append(r)
        plan.gain /= (1.0 - z) / (1.0 - r)  # keep this factor's DC gain
        plan.handled.append(complex(z))
        # group delay at DC of the all-pass (1 − z q⁻¹)/(1 − r q⁻¹) left in G·G*
        plan.lag += float(np.real(r / (1.0 - r)) - np.real(z / (1.0 - z)))
    _drop_circle(plan, circle)
    return plan


def _zpetc(unstable: ComplexArray, circle: ComplexArray, opts: _Options) -> _Plan:
    plan = _Plan()
    for z in np.concatenate([unstable, circle]):
        # B_u*(q⁻¹)/B_u(1)² per factor: (−z)(1 − q⁻¹/z)/(1 − z)², one sample of preview
        plan.zeros.append(1.0 / z)
        plan.gain *= -z / (1.0 - z) ** 2
        plan.preview += 1
        plan.handled.append(complex(z))
    return plan


def _noncausal(unstable: ComplexArray, circle: ComplexArray, opts: _Options) -> _Plan:
    plan = _Plan()
    for z in unstable:
        # 1/(1 − z q⁻¹) = −(1/z)·q/(1 − q/z): anti-causal and stable
        plan.anti.append(1.0 / z)
        plan.gain *= -1.0 / z
        plan.preview += 1
        plan.handled.append(complex(z))
    _drop_circle(plan, circle)
    return plan


def _preview(unstable: ComplexArray, circle: ComplexArray, opts: _Options) -> _Plan:
    plan = _noncausal(unstable, circle, opts)
    if not plan.anti:
        return plan
    # the backward part 1/Π(1 − w q) = Σₖ h[k] qᵏ, truncated where |h| falls below tol·max|h|:
    # Σₖ₌₀ᴺ h[k] qᵏ = q^N·F(q⁻¹), F = h[N], ..., h[0] — a causal FIR and N samples of preview
    anti = _real_poly(np.array(plan.anti, dtype=np.complex128))
    imp = np.zeros(opts.max_preview + 2)
    imp[0] = 1.0
    h = lfilter([1.0], anti, imp)
    big = np.flatnonzero(np.abs(h) > opts.preview_tol * np.max(np.abs(h)))
    n = int(big[-1])
    if n > opts.max_preview:
        slow = plan.handled[int(np.argmin(np.abs(np.abs(np.array(plan.handled)) - 1.0)))]
        raise InputError(
            f"zero {slow:.4g} is too close to the unit circle for a finite preview: more than "
            f"max_preview = {opts.max_preview} samples needed; use method='noncausal' (batch) "
            f"or 'reflect', or raise max_preview / preview_tol"
        )
    plan.fir = h[: n + 1][::-1].copy()
    plan.anti = []
    plan.preview += n
    return plan


def _direct(unstable: ComplexArray, circle: ComplexArray, opts: _Options) -> _Plan:
    if unstable.size:
        shown = ", ".join(f"{z:.4g}" for z in unstable)
        raise InputError(
            f"method 'direct' cannot invert a non-minimum-phase model: zeros outside the unit "
            f"circle at {shown} would be unstable poles; use method='reflect', 'zpetc' or "
            f"'noncausal'"
        )
    plan = _Plan()
    _drop_circle(plan, circle)
    return plan


#: Stabilisation methods by name: each maps (unstable zeros, on-circle zeros) to a plan.
METHODS: dict[str, Callable[[ComplexArray, ComplexArray, _Options], _Plan]] = {
    "reflect": _reflect,
    "zpetc": _zpetc,
    "noncausal": _noncausal,
    "preview": _preview,
    "direct": _direct,
}


def _real_poly(roots: ComplexArray) -> FloatArray:
    """Coefficients of Π(1 − r q⁻¹) for a conjugate-closed set of roots."""
    p = np.poly(roots) if roots.size else np.array([1.0])
    return np.ascontiguousarray(np.real(p), dtype=np.float64)


def _sos(zeros: ComplexArray, poles: ComplexArray, gain: float) -> FloatArray:
    # a q⁻¹ factor form is H(z) = k·z^(np−nz)·Π(z − zᵢ)/Π(z − pⱼ): pad with roots at the origin
    nz, np_ = zeros.size, poles.size
    z = np.concatenate([zeros, np.zeros(max(np_ - nz, 0))])
    p = np.concatenate([poles, np.zeros(max(nz - np_, 0))])
    if z.size == 0:
        return np.array([[gain, 0.0, 0.0, 1.0, 0.0, 0.0]])
    out: FloatArray = zpk2sos(z, p, gain)
    return out


def _frozen(x: ArrayLike, dtype: type = np.float64) -> Any:
    arr: Any = np.array(x, dtype=dtype, copy=True)
    arr.flags.writeable = False
    return arr


@dataclass(frozen=True)
class Inverse:
    r"""A stabilised inverse of ``G = b/a``: causal part, anti-causal part, preview.

    The reconstruction is

    .. math::

        \hat u(t) = \Big[ H_c(q^{-1})\, \frac{1}{A_{anti}(q)}\, y \Big](t + n_{pre}),

    with ``H_c = b_inv/a_inv`` (also as ``sos``) run forwards, ``1/A_anti(q)`` run backwards in
    time (only for ``method="noncausal"``) and ``n_pre = preview`` samples of advance (the
    delay ``nk`` plus one per zero handled by ZPETC or run backwards).

    Attributes
    ----------
    method : str
        One of :data:`METHODS`.
    ts : float
        Sample time in s.
    td : float
        Reference-filter constant ``Td``.
    b, a : ndarray
        The direct model (``a`` monic, ``b`` with its ``nk`` leading zeros).
    nk : int
        Input delay of the direct model in samples.
    zeros, poles : ndarray of complex
        Roots of the causal part in factor form ``gain·Π(1 − zᵢq⁻¹)/Π(1 − pⱼq⁻¹)``.
    gain : float
        Gain of the causal part.
    b_inv, a_inv : ndarray
        The causal part as polynomials in q⁻¹ (``a_inv`` monic), :attr:`fir` included.
    sos : ndarray, shape (n_sections, 6)
        The causal part as second-order sections (scipy ``sosfilt`` layout), without
        :attr:`fir`.
    anti : ndarray
        ``A_anti`` as coefficients ``[1, c1, ...]`` of ``1 + c1·q + ...``; ``[1]`` when causal.
    preview : int
        Advance in samples that :func:`reconstruct` applies.
    highpass_hz : float or None
        Cut-off of the high-pass replacing zeros at DC.
    highpass_order : int
        Its order (0 when none).
    unstable_zeros, circle_zeros, dc_zeros : ndarray of complex
        The direct model's zeros outside the circle, on it away from DC, and at DC.
    handled : ndarray of complex
        Zeros reflected (``reflect``), mirrored (``zpetc``), run backwards (``noncausal``) or
        expanded in a truncated backward series (``preview``).
    uc_tol : float
        Unit-circle band used to sort the zeros.
    align : int
        Samples of preview added to align the reflection's all-pass delay (``reflect``).
    fir : ndarray
        Causal FIR run before the sections (``preview``; ``[1]`` otherwise). ``b_inv``
        includes it, ``sos`` does not.
    """

    method: str
    ts: float
    td: float
    b: FloatArray
    a: FloatArray
    nk: int
    zeros: ComplexArray
    poles: ComplexArray
    gain: float
    b_inv: FloatArray
    a_inv: FloatArray
    sos: FloatArray
    anti: FloatArray
    preview: int
    highpass_hz: float | None
    highpass_order: int
    unstable_zeros: ComplexArray
    circle_zeros: ComplexArray
    dc_zeros: ComplexArray
    handled: ComplexArray
    uc_tol: float = DEFAULT_UC_TOL
    align: int = 0
    fir: FloatArray = field(default_factory=lambda: _frozen([1.0]))

    @property
    def causal(self) -> bool:
        """Whether the inverse streams (no anti-causal part)."""
        return self.anti.size == 1

    @property
    def stable(self) -> bool:
        """Whether every pole of the causal part and of the backward part is inside |z| < 1."""
        anti_roots = _roots_q(self.anti)
        return bool(np.all(np.abs(self.poles) < 1.0) and np.all(np.abs(anti_roots) < 1.0))

    def summary(self) -> dict[str, Any]:
        """A short, JSON-ready description for reports (``--json``) and logs."""
        return {
            "method": self.method,
            "stable": self.stable,
            "causal": self.causal,
            "preview_samples": self.preview,
            "preview_s": self.preview * self.ts,
            "td": self.td,
            "nk": self.nk,
            "unstable_zeros": len(self.unstable_zeros),
            "circle_zeros": len(self.circle_zeros),
            "dc_zeros": len(self.dc_zeros),
            "highpass_hz": self.highpass_hz,
            "highpass_order": self.highpass_order,
            "sections": int(self.sos.shape[0]),
            "fir_taps": int(self.fir.size) if self.fir.size > 1 else 0,
        }

    def highpass_sos(self) -> FloatArray | None:
        """The high-pass the reconstruction carries (``None`` without one), as SOS.

        Filter the true input with it (``sosfilt``) to compare like with like.
        """
        if self.highpass_hz is None:
            return None
        out: FloatArray = butter(
            self.highpass_order, self.highpass_hz, btype="highpass", fs=1.0 / self.ts, output="sos"
        )
        return out

    def frequency_response(self, omega: ArrayLike) -> ComplexArray:
        """``Ĥ(e^{jωTs})`` of the whole inverse, preview and backward part included.

        Parameters
        ----------
        omega : array_like
            Angular frequencies in rad/s (as :meth:`PolyModel.frequency_response
            <axlebox.process.sysid.PolyModel.frequency_response>` and python-control).
        """
        ww = np.asarray(omega, dtype=np.float64) * self.ts
        _, hc = freqz(self.b_inv, self.a_inv, worN=ww)
        forward = np.exp(1j * np.outer(ww, np.arange(self.anti.size))) @ self.anti
        out: ComplexArray = hc * np.exp(1j * ww * self.preview) / forward
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (complex numbers as ``[re, im]``), read back by :meth:`from_dict`."""
        return {
            "schema": SCHEMA,
            "method": self.method,
            "ts": self.ts,
            "td": self.td,
            "b": self.b.tolist(),
            "a": self.a.tolist(),
            "nk": self.nk,
            "zeros": _cpl(self.zeros),
            "poles": _cpl(self.poles),
            "gain": self.gain,
            "b_inv": self.b_inv.tolist(),
            "a_inv": self.a_inv.tolist(),
            "sos": self.sos.tolist(),
            "anti": self.anti.tolist(),
            "preview": self.preview,
            "highpass_hz": self.highpass_hz,
            "highpass_order": self.highpass_order,
            "unstable_zeros": _cpl(self.unstable_zeros),
            "circle_zeros": _cpl(self.circle_zeros),
            "dc_zeros": _cpl(self.dc_zeros),
            "handled": _cpl(self.handled),
            "uc_tol": self.uc_tol,
            "align": self.align,
            "fir": self.fir.tolist(),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Inverse:
        """Rebuild from :meth:`to_dict` output (e.g. the ``inverse`` entry of a model file)."""
        if not isinstance(d, dict) or d.get("schema") != SCHEMA:
            got = d.get("schema") if isinstance(d, dict) else type(d).__name__
            raise ConfigError(f"inverse entry must have schema {SCHEMA!r}, got {got!r}")
        try:
            if d["method"] not in METHODS:
                raise ConfigError(
                    f"inverse method {d['method']!r} unknown; expected {sorted(METHODS)}"
                )
            sos = np.array(d["sos"], dtype=np.float64).reshape(-1, 6)
            return cls(
                method=str(d["method"]),
                ts=float(d["ts"]),
                td=float(d["td"]),
                b=_frozen(d["b"]),
                a=_frozen(d["a"]),
                nk=int(d["nk"]),
                zeros=_uncpl(d["zeros"]),
                poles=_uncpl(d["poles"]),
                gain=float(d["gain"]),
                b_inv=_frozen(d["b_inv"]),
                a_inv=_frozen(d["a_inv"]),
                sos=_frozen(sos),
                anti=_frozen(d["anti"]),
                preview=int(d["preview"]),
                highpass_hz=None if d["highpass_hz"] is None else float(d["highpass_hz"]),
                highpass_order=int(d["highpass_order"]),
                unstable_zeros=_uncpl(d["unstable_zeros"]),
                circle_zeros=_uncpl(d["circle_zeros"]),
                dc_zeros=_uncpl(d["dc_zeros"]),
                handled=_uncpl(d["handled"]),
                uc_tol=float(d.get("uc_tol", DEFAULT_UC_TOL)),
                align=int(d.get("align", 0)),
                fir=_frozen(d.get("fir", [1.0])),
            )
        except (KeyError, TypeError, ValueError) as err:
            if isinstance(err, ConfigError):
                raise
            raise ConfigError(f"inverse entry is invalid: {err!r}") from err


def _cpl(z: ComplexArray) -> list[list[float]]:
    return [[float(v.real), float(v.imag)] for v in np.asarray(z, dtype=np.complex128)]


def _uncpl(x: Any) -> ComplexArray:
    arr = np.array(x, dtype=np.float64).reshape(-1, 2)
    out: ComplexArray = _frozen(arr[:, 0] + 1j * arr[:, 1], np.complex128)
    return out


def _roots_q(anti: FloatArray) -> ComplexArray:
    """Roots w of 1 + c1·q + ... written as Π(1 − w q)."""
    if anti.size <= 1:
        return np.zeros(0, dtype=np.complex128)
    # [1, c1, ..., cn] read in descending powers is Π(x − w): the w are its roots
    out: ComplexArray = np.roots(anti).astype(np.complex128)
    return out


def invert(
    b: ArrayLike,
    a: ArrayLike,
    *,
    method: str = "reflect",
    ts: float = 1.0,
    td: float = DEFAULT_TD,
    highpass_hz: float | None = None,
    highpass_order: int | None = None,
    uc_tol: float = DEFAULT_UC_TOL,
    align: bool = True,
    preview_tol: float = 1e-6,
    max_preview: int = 256,
) -> Inverse:
    r"""Stabilised inverse ``G* = G_r/G`` of the direct model ``G = b/a`` (polynomials in q⁻¹).

    Parameters
    ----------
    b, a : array_like
        Direct model, MATLAB/scipy order (``b`` with ``nk`` leading zeros; ``a`` is normalised
        to monic). For a :class:`~axlebox.process.sysid.PolyModel` pass
        ``b = B`` and ``a = A·F`` (the deterministic part).
    method : {"reflect", "zpetc", "noncausal", "preview", "direct"}
        How zeros outside the unit circle are handled (module docstring).
    ts : float
        Sample time in s (used for the high-pass).
    td : float
        Reference-filter constant, ``0 ≤ Td < 1`` (:data:`DEFAULT_TD` = 0: pure delay,
        compensated exactly in batch).
    highpass_hz : float, optional
        Cut-off of the Butterworth high-pass that replaces zeros at/near ``z = 1``, e.g.
        :func:`~axlebox.process.invert.band.highpass_cutoff` ``(v, λ_max)``. Required when
        ``b`` has a zero at ``z = 1``; it acts only when the model has zeros at DC (zeros
        whose equivalent frequency is below it), and is then recorded in the inverse.
    highpass_order : int, optional
        Order ``p`` of that high-pass, at least the number ``m`` of zeros at DC. Default
        ``m + 1``: the one extra zero at ``z = 1`` also rejects a constant offset (sensor bias)
        on ``y``; with ``p = m`` a bias gives a constant offset of ``û``, bounded but not zero.
        The reconstruction is the input high-passed by :meth:`Inverse.highpass_sos`.
    uc_tol : float
        Zeros with ``||z| − 1| ≤ uc_tol`` count as on the unit circle.
    align : bool
        For ``reflect``: add the all-pass's DC group delay (rounded) to the preview.
    preview_tol : float
        For ``preview``: truncate each backward series where ``|1/z|^(N+1) ≤ preview_tol``.
    max_preview : int
        For ``preview``: most samples ``N`` allowed per zero (refuses zeros too near the circle).

    Returns
    -------
    Inverse

    Examples
    --------
    >>> inv = invert([0.0, 1.0, -1.5], [1.0, -0.5], method="reflect")  # zero at 1.5
    >>> inv.stable, inv.preview, inv.align  # nk = 1 plus the all-pass's 5 samples
    (True, 6, 5)
    >>> round(float(inv.frequency_response([0.0])[0].real), 12)  # 1/G(1), G(1) = −1
    -1.0
    """
    if method not in METHODS:
        raise InputError(f"unknown inversion method {method!r}; expected one of {sorted(METHODS)}")
    bb, aa, nk = as_model(b, a)
    step = positive(ts, "ts")
    tdv = float(td)
    if not (np.isfinite(tdv) and 0.0 <= tdv < 1.0):
        raise InputError(f"td must be in [0, 1), got {td!r}")
    split = split_zeros(bb, ts=step, highpass_hz=highpass_hz, uc_tol=uc_tol)
    m = split.dc.size
    if m and highpass_hz is None:
        raise InputError(
            f"b has {m} zero(s) at z = 1 (a differentiator, e.g. displacement → acceleration): "
            f"the exact inverse integrates and drifts; give highpass_hz (e.g. "
            f"highpass_cutoff(speed, lambda_max))"
        )
    tol = float(preview_tol)
    if not (np.isfinite(tol) and 0.0 < tol < 1.0):
        raise InputError(f"preview_tol must be in (0, 1), got {preview_tol!r}")
    opts = _Options(preview_tol=tol, max_preview=int(max_preview))
    plan = METHODS[method](split.unstable, split.circle, opts)

    zeros: list[complex] = list(np.roots(aa)) + plan.zeros  # poles of G become zeros
    poles: list[complex] = list(split.stable) + plan.poles
    gain = plan.gain / bb[nk]
    hp_order = 0
    fc: float | None = None
    if highpass_hz is not None:
        fc = positive(highpass_hz, "highpass_hz")
        if fc >= 0.5 / step:
            raise InputError(f"highpass_hz = {fc!r} must be below Nyquist {0.5 / step!r} Hz")
    if m:
        assert fc is not None
        hp_order = m + 1 if highpass_order is None else int(highpass_order)
        if hp_order < m:
            raise InputError(
                f"highpass_order must be ≥ the {m} zero(s) at DC it cancels, got {highpass_order!r}"
            )
        _, p_hp, k_hp = butter(hp_order, fc, btype="highpass", fs=1.0 / step, output="zpk")
        # the high-pass's zeros at z = 1 cancel the m integrators 1/(1 − q⁻¹) exactly
        zeros += [1.0 + 0.0j] * (hp_order - m)
        poles += list(p_hp)
        gain *= k_hp
    if nk and tdv > 0.0:
        poles += [tdv + 0.0j] * nk
        gain *= (1.0 - tdv) ** nk

    shift = round(plan.lag) if align else 0
    z_arr = np.array(zeros, dtype=np.complex128)
    p_arr = np.array(poles, dtype=np.complex128)
    k = float(np.real(gain))
    b_inv = np.convolve(k * _real_poly(z_arr), plan.fir)
    a_inv = _real_poly(p_arr)
    anti = _real_poly(np.array(plan.anti, dtype=np.complex128))
    return Inverse(
        method=method,
        ts=step,
        td=tdv,
        b=_frozen(bb),
        a=_frozen(aa),
        nk=nk,
        zeros=_frozen(z_arr, np.complex128),
        poles=_frozen(p_arr, np.complex128),
        gain=k,
        b_inv=_frozen(b_inv),
        a_inv=_frozen(a_inv),
        sos=_frozen(_sos(z_arr, p_arr, k)),
        anti=_frozen(anti),
        preview=nk + plan.preview + shift,
        highpass_hz=fc if m else None,
        highpass_order=hp_order,
        unstable_zeros=_frozen(split.unstable, np.complex128),
        circle_zeros=_frozen(split.circle, np.complex128),
        dc_zeros=_frozen(split.dc, np.complex128),
        handled=_frozen(np.array(plan.handled, dtype=np.complex128), np.complex128),
        uc_tol=float(uc_tol),
        align=shift,
        fir=_frozen(plan.fir),
    )

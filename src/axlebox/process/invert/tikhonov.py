r"""Tikhonov-regularised deconvolution, block-wise in the frequency domain (cost linear in N).

For direct models ``G_c = b_c/a_c`` from one input to ``n_ch`` responses (one channel: the
SISO case; several: the SIMO direct model's regularised least-squares inverse),

.. math::

    \hat u = \arg\min_u \sum_c \lVert y_c - G_c u\rVert^2 + \lambda \lVert D u\rVert^2,
    \qquad D = (1 - q^{-1})^{d},

is, frequency by frequency,

.. math::

    \hat U_k = \frac{\sum_c \overline{H_{c,k}}\,Y_{c,k}}{\sum_c |H_{c,k}|^2 + \lambda |D_k|^2}.

``d = 0`` penalises the size of ``u``, ``d = 1, 2`` its slope and curvature (smooth inputs).

**Blocks.** The record is cut into frames of ``block`` samples with a periodic Hann window
at 50 % overlap (the windows sum to one), each frame zero-padded by ``block/2`` on both
sides, deconvolved by FFT and overlap-added. The regularised inverse is two-sided; the
padding holds its tails, so the result is the linear (not circular) deconvolution as long as
the inverse's impulse response decays within ``block/2`` samples. Cost ``O(N log block)``.

**λ by GCV** (or given: GCV assumes the unexplained part of ``y`` is white noise; where it
is not — other excitation paths, bias, drift — GCV over-smooths, and a warning says so;
choose λ on a validation record instead). With the influence
``a_k = S_k/(S_k + λ|D_k|^2)``, ``S_k = Σ_c |H_{c,k}|^2``,

.. math::

    \mathrm{GCV}(\lambda) = \frac{\frac{1}{n}\sum_k \mathrm{E}\lVert (I - P_k) Y_k\rVert^2}
                                 {\big(\frac{1}{n}\sum_k (n_{ch} - a_k)\big)^2},
    \qquad \lVert (I - P_k)Y_k\rVert^2 = \Big(\lVert Y_k\rVert^2 - \frac{|H_k^H Y_k|^2}{S_k}\Big)
        + \frac{|H_k^H Y_k|^2}{S_k}\Big(\frac{\lambda|D_k|^2}{E_k}\Big)^2,
    \quad E_k = S_k + \lambda|D_k|^2,

the expectations taken as averages over the frames (Welch-like), so choosing λ costs one
pass. λ is searched on a log grid relative to ``max S_k`` and refined around the minimum.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.signal import freqz

from axlebox.errors import AxleboxWarning, InputError
from axlebox.process.arrays import FloatArray, as_channels, positive
from axlebox.process.invert.polynomials import as_model

__all__ = ["TikhonovResult", "tikhonov_deconvolve"]


@dataclass(frozen=True)
class TikhonovResult:
    """Result of :func:`tikhonov_deconvolve`.

    Attributes
    ----------
    u : ndarray, shape (n_samples,)
        The estimated input, aligned with ``y``.
    lam : float
        Regularisation weight used, relative to ``max S_k`` in the band (``λ/max S``).
    lam_abs : float
        The same in the units of ``|H|²`` (the λ of the formulas).
    order : int
        Order ``d`` of the difference operator.
    block : int
        Frame length.
    grid : ndarray
        Relative λ values searched (empty when ``lam`` was given).
    gcv : ndarray
        GCV value at each grid point.
    """

    u: FloatArray
    lam: float
    lam_abs: float
    order: int
    block: int
    grid: FloatArray
    gcv: FloatArray


def _models(
    b: ArrayLike | Sequence[tuple[ArrayLike, ArrayLike]], a: ArrayLike | None
) -> list[tuple[FloatArray, FloatArray]]:
    if a is not None:
        bb, aa, _ = as_model(b, a)  # type: ignore[arg-type]
        return [(bb, aa)]
    models: list[Any] = list(b)  # type: ignore[arg-type]
    if not models:
        raise InputError("models must list at least one (b, a) pair")
    out = []
    for i, m in enumerate(models):
        try:
            mb, ma = m
        except (TypeError, ValueError) as err:
            raise InputError(f"models[{i}] must be a (b, a) pair") from err
        bb, aa, _ = as_model(mb, ma)
        out.append((bb, aa))
    return out


def _frames(n: int, block: int) -> list[int]:
    hop = block // 2
    # starts of the windowed frames, on a grid offset by −hop so every sample is covered twice
    return list(range(-hop, n, hop))


def tikhonov_deconvolve(
    b: ArrayLike | Sequence[tuple[ArrayLike, ArrayLike]],
    a: ArrayLike | None,
    y: ArrayLike,
    *,
    lam: float | str = "gcv",
    order: int = 0,
    block: int = 4096,
    n_grid: int = 49,
    ts: float = 1.0,
    band_hz: tuple[float, float] | None = None,
) -> TikhonovResult:
    r"""Regularised deconvolution of ``y`` by ``G = b/a`` (or by several models at once).

    Parameters
    ----------
    b, a : array_like
        The direct model in q⁻¹. For several response channels pass a list of ``(b, a)``
        pairs as ``b`` and ``a=None``.
    y : array_like, shape (n_samples,) or (n_samples, n_ch)
        The responses, one column per model.
    lam : float or "gcv"
        Regularisation weight **relative to** ``max S_k`` in the band (so 1e-6 means the same
        thing for a force → acceleration and a displacement → acceleration model), or
        ``"gcv"`` to choose it by generalised cross-validation.
    order : {0, 1, 2}
        Order of the difference operator ``D``. Default 0: it shrinks the bins where ``|H|``
        is small, whichever band that is (long waves, for irregularity → acceleration).
        ``order=2`` shrinks high frequencies only: better for a low-pass plant with white
        sensor noise (bench: Pearson 0.99996 vs 0.9953), useless where ``|H|`` is small at
        low frequencies.
    block : int
        Frame length (even, ≥ 64); the inverse's impulse response must decay within
        ``block/2`` samples.
    n_grid : int
        Points of the GCV grid.
    ts : float
        Sample time in s (for ``band_hz``).
    band_hz : (float, float), optional
        Only give back this band: the estimate is zero outside it and GCV scores only the
        bins inside. Use it to leave out what the response cannot see (long waves below
        ``v/λ_max``): low-frequency response content the model does not explain (bias, drift,
        other paths) otherwise drives GCV to an over-smoothing λ.

    Returns
    -------
    TikhonovResult
    """
    models = _models(b, a)
    step = positive(ts, "ts")
    yy = as_channels(y, "y", min_len=2)
    if yy.shape[1] != len(models):
        raise InputError(f"y has {yy.shape[1]} channel(s) but {len(models)} model(s) were given")
    if order not in (0, 1, 2):
        raise InputError(f"order must be 0, 1 or 2, got {order!r}")
    nb = int(block)
    if nb < 64 or nb % 2:
        raise InputError(f"block must be an even number ≥ 64, got {block!r}")
    n = yy.shape[0]
    nfft = 2 * nb
    pad = nb // 2
    w = np.linspace(0.0, np.pi, nfft // 2 + 1)
    if band_hz is None:
        mask = np.ones(w.size, dtype=bool)
    else:
        lo, hi = float(band_hz[0]), float(band_hz[1])
        nyq = 0.5 / step
        if not (np.isfinite(lo) and np.isfinite(hi) and 0.0 <= lo < hi and lo < nyq):
            raise InputError(
                f"band_hz must satisfy 0 ≤ low < high, low < {nyq:g} Hz, got {band_hz!r}"
            )
        f = w / (2.0 * np.pi * step)
        mask = (f >= lo) & (f <= hi)
    h = np.stack([freqz(mb, ma, worN=w)[1] for mb, ma in models], axis=1)  # (nf, n_ch)
    s = np.sum(np.abs(h) ** 2, axis=1)
    d2 = np.abs(1.0 - np.exp(-1j * w)) ** (2 * order)
    window = 0.5 - 0.5 * np.cos(2.0 * np.pi * np.arange(nb) / nb)  # periodic Hann
    starts = _frames(n, nb)

    def frame(start: int) -> FloatArray:
        seg = np.zeros((nb, yy.shape[1]))
        lo, hi = max(start, 0), min(start + nb, n)
        seg[lo - start : hi - start] = yy[lo:hi]
        return seg * window[:, None]

    grid = np.zeros(0)
    gcv = np.zeros(0)
    if isinstance(lam, str):
        if lam != "gcv":
            raise InputError(f"lam must be a number > 0 or 'gcv', got {lam!r}")
        perp = np.zeros(w.size)  # E‖Y‖² − E|HᴴY|²/S: the part no input can explain
        par = np.zeros(w.size)  # E|HᴴY|²/S
        s_safe = np.where(s > 0.0, s, np.inf)
        for start in starts:
            spec = np.fft.rfft(frame(start), n=nfft, axis=0)
            power = np.sum(np.abs(spec) ** 2, axis=1)
            proj = np.abs(np.sum(np.conj(h) * spec, axis=1)) ** 2 / s_safe
            perp += np.maximum(power - proj, 0.0)
            par += proj
        grid, gcv = _gcv_search(s, d2, perp, par, yy.shape[1], n_grid, mask)
        best = int(np.argmin(gcv))
        lam_v = float(grid[best])
        top = float(np.max(s[mask]))
        reg = lam_v * d2[mask]
        shrink = reg / np.where(s[mask] + reg > 0.0, s[mask] + reg, 1.0)
        if best in (0, grid.size - 1) or float(np.min(shrink)) > 0.5:
            # every bin in band at least halved: GCV has taken the data for noise
            warnings.warn(
                f"GCV chose λ = {lam_v / top:.3g}·max|H|², at the edge of its grid or "
                f"halving every bin of the band: an unreliable choice (response content the "
                f"model does not explain is not white noise); give lam explicitly, e.g. "
                f"chosen on a validation ride",
                AxleboxWarning,
                stacklevel=2,
            )
    else:
        rel = float(lam)
        if not np.isfinite(rel) or rel <= 0.0:
            raise InputError(f"lam must be a number > 0 or 'gcv', got {lam!r}")
        top = float(np.max(s[mask])) if np.any(mask) else 0.0
        if top <= 0.0:
            raise InputError("the model's frequency response is zero in the band")
        lam_v = rel * top

    den = s + lam_v * d2
    # bins where S and |D|² both vanish (a zero at DC with order ≥ 1) give nothing back
    keep = (den > 0.0) & mask
    gain = np.where(keep, 1.0, 0.0)[:, None] * np.conj(h) / np.where(den > 0, den, 1.0)[:, None]
    out = np.zeros(n + 2 * nb + nfft)
    off = nb  # output index of sample 0 (room for frames that start before 0)
    for start in starts:
        spec = np.fft.rfft(frame(start), n=nfft, axis=0)
        # the frame sits at [pad, pad + nb) of the padded buffer: roll it there in frequency
        uk = np.sum(gain * spec, axis=1) * np.exp(-1j * w * pad)
        seg = np.fft.irfft(uk, n=nfft)
        at = off + start - pad
        out[at : at + nfft] += seg
    u = np.ascontiguousarray(out[off : off + n])
    return TikhonovResult(u, lam_v / top, lam_v, order, nb, grid / top, gcv)


def _gcv_search(
    s: FloatArray,
    d2: FloatArray,
    perp: FloatArray,
    par: FloatArray,
    n_ch: int,
    n_grid: int,
    mask: NDArray[np.bool_],
) -> tuple[FloatArray, FloatArray]:
    # rfft bins stand for two-sided bins: weight interior ones twice; bins out of band: 0
    wt = np.full(s.size, 2.0)
    wt[0] = wt[-1] = 1.0
    wt = np.where(mask, wt, 0.0)
    if not np.any(wt > 0.0):
        raise InputError("band_hz holds no frequency bin of the block; widen it or the block")
    scale = float(np.max(s[mask])) if np.any(mask) else 0.0
    if scale <= 0.0:
        raise InputError("the model's frequency response is zero everywhere")

    def value(lam: FloatArray) -> FloatArray:
        # ‖(I − P)Y‖² = perp + par·(λ|D|²/E)² and n_ch − a = (n_ch − 1) + λ|D|²/E, in forms
        # free of the cancellation that 2/E − S/E² suffers at small λ
        reg = lam[:, None] * d2[None, :]
        den = s[None, :] + reg
        frac = np.where(den > 0.0, reg / np.where(den > 0.0, den, 1.0), 1.0)
        resid = perp[None, :] + par[None, :] * frac**2
        num = np.sum(wt * resid, axis=1)
        tr = np.sum(wt * ((n_ch - 1) + frac), axis=1)
        out: FloatArray = num / np.maximum(tr, 1e-300) ** 2
        return out

    coarse = scale * np.logspace(-14, 2, max(int(n_grid), 5))
    vc = value(coarse)
    i = int(np.argmin(vc))
    lo, hi = coarse[max(i - 1, 0)], coarse[min(i + 1, coarse.size - 1)]
    fine = np.geomspace(lo, hi, 25)
    grid = np.concatenate([coarse, fine])
    vals = np.concatenate([vc, value(fine)])
    order = np.argsort(grid)
    return grid[order], vals[order]

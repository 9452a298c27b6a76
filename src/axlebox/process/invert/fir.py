r"""Directly identified multi-input inverse: two-sided FIR ridge regression (the "floor").

From ``n_ch`` response channels (e.g. 4 axle boxes + frame, 3 axes each) to one input,

.. math::

    \hat u(t) = \bar u + \sum_{c=1}^{n_{ch}} \sum_{l=l_0}^{l_1} w_{l,c}\,
        \frac{y_c(t - l) - \bar y_c}{\sigma_c},
    \qquad l_0 \le 0 \le l_1,

negative lags looking ahead (batch). The weights solve the ridge problem
``min ‖u − Xw‖² + λ‖w‖²`` through the correlation-method normal equations: the Gram matrix
of the lagged, standardised channels is block-Toeplitz, built from FFT cross-correlations in
``O(n_ch² N log N)`` (the edge terms, ``O(|l|/N)``, are those of zero-padded regressors).
λ is chosen by GCV from one eigendecomposition of the Gram matrix ``G = VEVᵀ``:

.. math::

    \mathrm{RSS}(\lambda) = u^T u - \sum_i \tilde r_i^2\Big(\frac{2}{e_i + \lambda}
        - \frac{e_i}{(e_i + \lambda)^2}\Big),\quad
    \mathrm{df} = \sum_i \frac{e_i}{e_i + \lambda},\quad
    \mathrm{GCV} = \frac{N\,\mathrm{RSS}}{(N - \mathrm{df})^2},\quad \tilde r = V^T X^T u.

Fit on identification rides, apply to others with :func:`fir_miso_apply`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy.linalg import toeplitz
from scipy.signal import oaconvolve

from axlebox.errors import ConfigError, InputError
from axlebox.process.invert._checks import FloatArray, as_channels, as_signal

__all__ = ["FIR_SCHEMA", "FirInverse", "fir_miso_apply", "fir_miso_fit"]

FIR_SCHEMA = "axlebox.fir-inverse/1"


@dataclass(frozen=True)
class FirInverse:
    """A two-sided multi-input FIR inverse.

    Attributes
    ----------
    weights : ndarray, shape (n_lags, n_ch)
        ``w[l − l0, c]``, applied to the standardised channels.
    lags : tuple of int
        ``(l0, l1)``, ``l0 ≤ 0 ≤ l1``; negative lags are future samples.
    y_mean, y_scale : ndarray, shape (n_ch,)
        Channel means and standard deviations of the identification data.
    u_mean : float
        Mean of the identification input.
    ridge : float
        λ used (on the standardised channels, per sample).
    """

    weights: FloatArray
    lags: tuple[int, int]
    y_mean: FloatArray
    y_scale: FloatArray
    u_mean: float
    ridge: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict for a model file."""
        return {
            "schema": FIR_SCHEMA,
            "weights": self.weights.tolist(),
            "lags": list(self.lags),
            "y_mean": self.y_mean.tolist(),
            "y_scale": self.y_scale.tolist(),
            "u_mean": self.u_mean,
            "ridge": self.ridge,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> FirInverse:
        """Rebuild from :meth:`to_dict` output."""
        if not isinstance(d, dict) or d.get("schema") != FIR_SCHEMA:
            got = d.get("schema") if isinstance(d, dict) else type(d).__name__
            raise ConfigError(f"FIR inverse entry must have schema {FIR_SCHEMA!r}, got {got!r}")
        try:
            w = np.array(d["weights"], dtype=np.float64)
            lo, hi = (int(v) for v in d["lags"])
            out = cls(
                w,
                (lo, hi),
                np.array(d["y_mean"], dtype=np.float64),
                np.array(d["y_scale"], dtype=np.float64),
                float(d["u_mean"]),
                float(d["ridge"]),
            )
        except (KeyError, TypeError, ValueError) as err:
            raise ConfigError(f"FIR inverse entry is invalid: {err!r}") from err
        if w.shape != (hi - lo + 1, out.y_mean.size) or out.y_scale.shape != out.y_mean.shape:
            raise ConfigError(f"FIR inverse entry has inconsistent shapes: weights {w.shape}")
        return out


def _lag_range(lags: int | tuple[int, int]) -> tuple[int, int]:
    if isinstance(lags, int | np.integer):
        if lags < 0:
            raise InputError(f"lags must be ≥ 0 (meaning −lags..lags), got {lags!r}")
        return -int(lags), int(lags)
    try:
        lo, hi = (int(v) for v in lags)
    except (TypeError, ValueError) as err:
        raise InputError(f"lags must be an int L or a pair (l0, l1), got {lags!r}") from err
    if not lo <= 0 <= hi:
        raise InputError(f"lags (l0, l1) must satisfy l0 ≤ 0 ≤ l1, got {lags!r}")
    return lo, hi


def _xcorr(x: FloatArray, u: FloatArray, max_lag: int) -> tuple[FloatArray, FloatArray]:
    """Cross-correlations r_cd[k] = Σ_s x_c[s]·x_d[s + k], r_cu[k] = Σ_s x_c[s]·u[s + k]."""
    n = x.shape[0]
    nfft = 1 << int(np.ceil(np.log2(n + max_lag + 1)))
    fx = np.fft.rfft(x, n=nfft, axis=0)
    fu = np.fft.rfft(u, n=nfft)
    ks = np.arange(-max_lag, max_lag + 1)
    n_ch = x.shape[1]
    rxx = np.empty((ks.size, n_ch, n_ch))
    # Σ_s a[s] b[s + k] = irfft(conj(A)·B)[k mod nfft]; one channel at a time bounds memory
    for c in range(n_ch):
        rxx[:, c, :] = np.fft.irfft(np.conj(fx[:, c : c + 1]) * fx, n=nfft, axis=0)[ks]
    rxu = np.fft.irfft(np.conj(fx) * fu[:, None], n=nfft, axis=0)[ks]
    return rxx, rxu  # (2L+1, n_ch, n_ch), (2L+1, n_ch), index k + max_lag


def fir_miso_fit(
    y: ArrayLike,
    u: ArrayLike,
    *,
    lags: int | tuple[int, int] = 50,
    ridge: float | str = "gcv",
) -> FirInverse:
    """Fit the two-sided FIR inverse from responses ``y`` to input ``u``.

    Parameters
    ----------
    y : array_like, shape (n_samples, n_ch)
        Response channels of the identification data (several rides: concatenate them; the
        junctions cost a few lags' worth of samples).
    u : array_like, shape (n_samples,)
        The input (e.g. measured contact force).
    lags : int or (int, int)
        ``L`` for lags ``−L..L``, or ``(l0, l1)`` with ``l0 ≤ 0 ≤ l1``.
    ridge : float or "gcv"
        λ on the standardised channels (relative to N: the penalty is ``N·λ‖w‖²``), or
        ``"gcv"``.
    """
    yy = as_channels(y, "y", min_len=2)
    uu = as_signal(u, "u", min_len=2)
    n, n_ch = yy.shape
    if uu.size != n:
        raise InputError(f"y has {n} samples but u has {uu.size}")
    lo, hi = _lag_range(lags)
    nl = hi - lo + 1
    if nl * n_ch >= n:
        raise InputError(f"{nl * n_ch} FIR weights need more than the {n} samples given")
    y_mean = yy.mean(axis=0)
    y_scale = yy.std(axis=0)
    if np.any(y_scale == 0.0):
        raise InputError(f"y channel(s) {np.flatnonzero(y_scale == 0.0).tolist()} are constant")
    x = (yy - y_mean) / y_scale
    u_mean = float(uu.mean())
    uc = uu - u_mean
    span = hi - lo
    rxx, rxu = _xcorr(x, uc, span)
    # Gram block (c, d) at (j1, j2): Σ_t x_c[t − l1] x_d[t − l2] = r_cd[l1 − l2]
    gram = np.empty((n_ch, nl, n_ch, nl))
    for c in range(n_ch):
        for d in range(n_ch):
            col = rxx[span : span + nl, c, d]  # l1 − l2 = 0, 1, ... (first column)
            row = rxx[span - np.arange(nl), c, d]  # l1 − l2 = 0, −1, ...
            gram[c, :, d, :] = toeplitz(col, row)
    g = gram.reshape(n_ch * nl, n_ch * nl)
    g = 0.5 * (g + g.T)
    # right side: Σ_t x_c[t − l] u[t] = r_cu[l]
    rhs = np.stack([rxu[span + lo + np.arange(nl), c] for c in range(n_ch)]).reshape(-1)
    e, v = np.linalg.eigh(g)
    e = np.maximum(e, 0.0)
    rt = v.T @ rhs
    if isinstance(ridge, str):
        if ridge != "gcv":
            raise InputError(f"ridge must be a number ≥ 0 or 'gcv', got {ridge!r}")
        uu2 = float(uc @ uc)
        grid = float(np.mean(e)) * np.logspace(-10, 1, 111)
        den = e[None, :] + grid[:, None]
        rss = uu2 - np.sum(rt[None, :] ** 2 * (2.0 / den - e[None, :] / den**2), axis=1)
        df = np.sum(e[None, :] / den, axis=1)
        lam = float(grid[np.argmin(n * np.maximum(rss, 0.0) / (n - df) ** 2)])
    else:
        lam = float(ridge) * n
        if not np.isfinite(lam) or lam < 0.0:
            raise InputError(f"ridge must be a number ≥ 0 or 'gcv', got {ridge!r}")
    with np.errstate(divide="ignore"):
        w = v @ np.where(e + lam > 0.0, rt / (e + lam), 0.0)
    weights = np.ascontiguousarray(w.reshape(n_ch, nl).T)
    return FirInverse(weights, (lo, hi), y_mean, y_scale, u_mean, lam / n)


def fir_miso_apply(inv: FirInverse, y: ArrayLike) -> FloatArray:
    """Apply a :class:`FirInverse` to responses ``y`` ``(n_samples, n_ch)`` (batch).

    Samples outside the record are taken as the identification mean (zero after
    standardising), so the first ``l1`` and last ``−l0`` samples are approximate.
    """
    yy = as_channels(y, "y", min_len=1)
    n_ch = inv.weights.shape[1]
    if yy.shape[1] != n_ch:
        raise InputError(f"y has {yy.shape[1]} channel(s); the FIR inverse was fit on {n_ch}")
    x = (yy - inv.y_mean) / inv.y_scale
    lo = inv.lags[0]
    n = yy.shape[0]
    out = np.full(n, inv.u_mean)
    for c in range(n_ch):
        full = oaconvolve(x[:, c], inv.weights[:, c])  # full[t − l0] = Σ_j w_j x[t − l0 − j]
        out += full[-lo : -lo + n]
    return out

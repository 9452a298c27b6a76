"""Model validation: residual tests, compare, residual spectrum, pole-stability diagram.

Everything returns data (frozen dataclasses); drawing is the viz stage's job.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.signal import welch
from scipy.stats import norm

from axlebox.errors import InputError
from axlebox.process.arrays import as_inputs, as_output
from axlebox.process.sysid.criteria import fit_percent
from axlebox.process.sysid.polymodel import PolyModel

__all__ = [
    "Comparison",
    "ResidualAnalysis",
    "Spectrum",
    "StabilityDiagram",
    "compare",
    "resid",
    "residual_spectrum",
    "stability_diagram",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ResidualAnalysis:
    """Residual auto- and residual–input cross-correlation with confidence bounds (``resid``).

    Attributes
    ----------
    residuals : ndarray, shape (n_samples,)
        One-step prediction errors ``e``.
    lags : ndarray, shape (max_lag + 1,)
        ``0 .. max_lag`` for the autocorrelation.
    autocorr : ndarray, shape (max_lag + 1,)
        ``r_ee(τ)/r_ee(0)``.
    cross_lags : ndarray, shape (2·max_lag + 1,)
        ``−max_lag .. max_lag``.
    crosscorr : ndarray, shape (n_inputs, 2·max_lag + 1)
        ``r_eu(τ)/sqrt(r_ee(0)·r_uu(0))`` with ``r_eu(τ) = (1/N)·Σ e(t)·u(t − τ)``; ``τ > 0`` is
        the input leading the residual (what a missed dynamic would show).
    bound : float
        ``z_{(1+confidence)/2}/√N``: the band a white residual independent of ``u`` stays in.
    confidence : float
    """

    residuals: FloatArray
    lags: NDArray[np.int64]
    autocorr: FloatArray
    cross_lags: NDArray[np.int64]
    crosscorr: FloatArray
    bound: float
    confidence: float

    @property
    def white(self) -> bool:
        """Whether every autocorrelation at lags ≥ 1 lies inside the bound."""
        return bool(np.all(np.abs(self.autocorr[1:]) <= self.bound))

    @property
    def independent(self) -> bool:
        """Whether every cross-correlation lies inside the bound."""
        return bool(np.all(np.abs(self.crosscorr) <= self.bound))


def _xcorr(a: FloatArray, b: FloatArray, max_lag: int) -> FloatArray:
    """``(1/N)·Σ a(t)·b(t − τ)`` for ``τ = −max_lag .. max_lag`` by FFT."""
    n = a.size
    nfft = 1 << int(np.ceil(np.log2(2 * n)))
    spec = np.fft.rfft(a, nfft) * np.conj(np.fft.rfft(b, nfft))
    full = np.fft.irfft(spec, nfft) / n  # full[τ] = Σ a(t) b(t − τ) (circular, padded)
    return np.concatenate([full[nfft - max_lag :], full[: max_lag + 1]])


def resid(
    model: PolyModel,
    y: ArrayLike,
    u: ArrayLike,
    *,
    max_lag: int = 25,
    confidence: float = 0.99,
) -> ResidualAnalysis:
    """Residual analysis on (validation) data, as MATLAB ``resid``.

    Parameters
    ----------
    model : PolyModel
    y, u : array_like
        Data (shapes as for the estimators).
    max_lag : int
        Largest lag ``M``.
    confidence : float
        Probability of the band, default 0.99.

    Returns
    -------
    ResidualAnalysis
    """
    yy = as_output(y)
    uu = as_inputs(u, yy.size)
    if not 0 < confidence < 1:
        raise InputError(f"confidence must be in (0, 1), got {confidence!r}")
    if isinstance(max_lag, bool) or not isinstance(max_lag, int) or not 0 < max_lag < yy.size:
        raise InputError(f"max_lag must be an integer in 1..{yy.size - 1}, got {max_lag!r}")
    e = model.residuals(yy, uu)
    n = e.size
    r_ee = _xcorr(e, e, max_lag)[max_lag:]
    ree0 = r_ee[0] if r_ee[0] > 0 else 1.0
    cross = np.empty((uu.shape[1], 2 * max_lag + 1))
    for i in range(uu.shape[1]):
        ui = uu[:, i] - uu[:, i].mean()
        ruu0 = float(ui @ ui) / n
        cross[i] = _xcorr(e, ui, max_lag) / np.sqrt(ree0 * (ruu0 if ruu0 > 0 else 1.0))
    return ResidualAnalysis(
        residuals=e,
        lags=np.arange(max_lag + 1),
        autocorr=r_ee / ree0,
        cross_lags=np.arange(-max_lag, max_lag + 1),
        crosscorr=cross,
        bound=float(norm.ppf(0.5 + confidence / 2.0) / np.sqrt(n)),
        confidence=float(confidence),
    )


@dataclass(frozen=True)
class Comparison:
    """Model output against measured output (``compare``)."""

    y: FloatArray
    yhat: FloatArray
    fit: float
    horizon: int | None


def compare(
    model: PolyModel,
    y: ArrayLike,
    u: ArrayLike,
    *,
    horizon: int | None = None,
    initial: str = "zero",
) -> Comparison:
    """Fit % of the model's simulation (``horizon=None``) or k-step prediction on data.

    ``fit = 100·(1 − ‖y − ŷ‖/‖y − ȳ‖)``; ``initial="estimate"`` fits the initial state by
    least squares (MATLAB ``compare``'s default), ``"zero"`` starts the filters at rest.
    """
    yy = as_output(y)
    yhat = model.predict(yy, u, horizon, initial=initial)
    return Comparison(y=yy, yhat=yhat, fit=fit_percent(yy, yhat), horizon=horizon)


@dataclass(frozen=True)
class Spectrum:
    """One-sided power spectral density (Welch) of the residuals, in (unit²)/Hz."""

    frequency: FloatArray
    psd: FloatArray


def residual_spectrum(
    model: PolyModel, y: ArrayLike, u: ArrayLike, *, nperseg: int = 256
) -> Spectrum:
    """Welch PSD of the one-step residuals; flat for a white innovation."""
    e = model.residuals(y, u)
    f, p = welch(e, fs=1.0 / model.Ts, nperseg=min(nperseg, e.size))
    return Spectrum(frequency=np.asarray(f), psd=np.asarray(p))


@dataclass(frozen=True)
class StabilityDiagram:
    """Pole-stability diagram data: one row per pole (upper half plane) per model.

    Attributes
    ----------
    order : ndarray of int
        The label of the model each pole belongs to (its order, increasing).
    frequency_hz, wn, zeta : ndarray
        Natural frequency (Hz and rad/s) and damping ratio of the pole.
    stable : ndarray of bool
        The pole persists: the previous model has a pole within ``freq_tol`` (relative) in
        frequency and ``damping_tol`` (absolute) in damping.
    """

    order: NDArray[np.int64]
    frequency_hz: FloatArray
    wn: FloatArray
    zeta: FloatArray
    stable: NDArray[np.bool_]


def stability_diagram(
    models: Sequence[PolyModel],
    *,
    orders: Sequence[int] | None = None,
    which: str = "io",
    freq_tol: float = 0.01,
    damping_tol: float = 0.05,
) -> StabilityDiagram:
    """Poles of models of increasing order, flagged where frequency and damping persist.

    Parameters
    ----------
    models : sequence of PolyModel
        Models of increasing order (e.g. ``[arx(y, u, n, n, nk) for n in range(2, 41)]``).
    orders : sequence of int, optional
        Labels for the models (default: the number of ``which`` poles of each).
    which : {"io", "all", "noise"}
        Which poles (see :meth:`PolyModel.poles`).
    freq_tol, damping_tol : float
        Persistence tolerances.

    Returns
    -------
    StabilityDiagram
        Poles at the origin or on the negative real axis have no oscillation and are skipped.
    """
    if orders is not None and len(orders) != len(models):
        raise InputError(f"orders must have {len(models)} entries, got {len(orders)}")
    rows_o, rows_wn, rows_z, rows_s = [], [], [], []
    prev: tuple[FloatArray, FloatArray] | None = None
    for k, m in enumerate(models):
        info = m.damp(which)
        keep = (info.poles.imag >= 0) & np.isfinite(info.wn) & (info.wn > 0)
        wn, zeta = info.wn[keep], info.zeta[keep]
        label = int(orders[k]) if orders is not None else int(info.poles.size)
        if prev is None or prev[0].size == 0:
            stable = np.zeros(wn.size, dtype=bool)
        else:
            dw = np.abs(wn[:, None] - prev[0][None, :]) / prev[0][None, :]
            dz = np.abs(zeta[:, None] - prev[1][None, :])
            stable = np.any((dw <= freq_tol) & (dz <= damping_tol), axis=1)
        rows_o.append(np.full(wn.size, label))
        rows_wn.append(wn)
        rows_z.append(zeta)
        rows_s.append(stable)
        prev = (wn, zeta)
    wn_all = np.concatenate(rows_wn) if rows_wn else np.zeros(0)
    return StabilityDiagram(
        order=np.concatenate(rows_o).astype(np.int64) if rows_o else np.zeros(0, np.int64),
        frequency_hz=wn_all / (2.0 * np.pi),
        wn=wn_all,
        zeta=np.concatenate(rows_z) if rows_z else np.zeros(0),
        stable=np.concatenate(rows_s) if rows_s else np.zeros(0, bool),
    )

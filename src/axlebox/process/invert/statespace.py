r"""State-space input estimators on a realisation of the direct model(s).

The direct models ``G_c = b_c/a_c`` (one input, ``n_ch ≥ 1`` responses) are realised with
their delays taken out: channel ``c`` is read ``nk_c`` samples ahead, ``y'_c(t) = y_c(t + nk_c)``,
and ``G_c q^{nk_c}`` has a direct feedthrough ``D_c = b_c[nk_c] ≠ 0``. Block-diagonally
(``scipy.signal.tf2ss`` per channel),

.. math::

    x_{k+1} = A x_k + B d_k + w_k, \qquad y'_k = C x_k + D d_k + v_k,
    \qquad w \sim (0, Q),\ v \sim (0, R).

:func:`gdm_estimate` — Gillijns & De Moor (2007, *Automatica* 43:934), unbiased minimum-variance
joint input–state estimation with direct feedthrough:

.. math::

    \tilde R = C P C^T + R,\quad M = (D^T \tilde R^{-1} D)^{-1} D^T \tilde R^{-1},\quad
    \hat d_k = M (y'_k - C\hat x_{k|k-1}),

    K = P C^T \tilde R^{-1},\quad \hat x_{k|k} = \hat x_{k|k-1} + K (y'_k - C\hat x_{k|k-1}
    - D \hat d_k),\quad \hat x_{k+1|k} = A\hat x_{k|k} + B\hat d_k,

with the covariance recursion of the paper iterated to its fixed point (steady-state gains,
so the estimator is an LTI filter). With one channel ``M = 1/D`` and the estimator *is* the
exact inverse (no regularisation; it needs a minimum-phase model); with several channels it
is the minimum-variance weighting of them.

:func:`akf_estimate` — augmented Kalman filter (Lourens et al. 2012) with a random-walk input,
``d_{k+1} = d_k + η_k``, ``η ∼ (0, q_input)``: the state ``[x; d]`` is estimated by a
steady-state Kalman filter, and for a batch record (``smooth=True``) by the steady-state
Rauch–Tung–Striebel smoother. ``q_input/r`` sets the bandwidth: noise is traded for lag.
The AKF stays stable on a non-minimum-phase model (its filtered estimate then lags and is
poor; the smoother recovers it); GDM needs a minimum-phase model and refuses others.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import ArrayLike
from scipy.linalg import block_diag, solve_discrete_are
from scipy.signal import tf2ss

from axlebox.errors import InputError
from axlebox.process.arrays import FloatArray, as_channels, positive
from axlebox.process.invert.polynomials import as_model

__all__ = ["StateSpace", "StateSpaceEstimate", "akf_estimate", "gdm_estimate", "realise"]


@dataclass(frozen=True)
class StateSpace:
    """Block-diagonal realisation of one-input direct models with their delays taken out.

    Attributes
    ----------
    A, B, C, D : ndarray
        ``(n, n)``, ``(n, 1)``, ``(n_ch, n)``, ``(n_ch, 1)``.
    nk : tuple of int
        Delay of each channel: channel ``c`` is read ``nk[c]`` samples ahead.
    """

    A: FloatArray
    B: FloatArray
    C: FloatArray
    D: FloatArray
    nk: tuple[int, ...]


def realise(models: Sequence[tuple[ArrayLike, ArrayLike]]) -> StateSpace:
    """State-space realisation (``tf2ss`` per channel, block-diagonal) of ``[(b, a), ...]``."""
    if len(models) == 0:
        raise InputError("models must list at least one (b, a) pair")
    blocks = []
    nks = []
    for mb, ma in models:
        bb, aa, nk = as_model(mb, ma)
        b0 = bb[nk:]
        m = max(b0.size, aa.size)
        # equal-length q⁻¹ arrays are the same coefficients in descending powers of z
        num = np.concatenate([b0, np.zeros(m - b0.size)])
        den = np.concatenate([aa, np.zeros(m - aa.size)])
        blocks.append(tf2ss(num, den))
        nks.append(nk)
    a_ = block_diag(*[blk[0] for blk in blocks]) if any(blk[0].size for blk in blocks) else None
    n = sum(blk[0].shape[0] for blk in blocks)
    amat = np.zeros((n, n)) if a_ is None else np.asarray(a_, dtype=np.float64)
    bmat = np.vstack([blk[1] for blk in blocks]).reshape(n, 1)
    cmat = np.zeros((len(blocks), n))
    col = 0
    for i, blk in enumerate(blocks):
        k = blk[0].shape[0]
        cmat[i, col : col + k] = blk[2].reshape(-1)
        col += k
    dmat = np.array([[float(blk[3].reshape(-1)[0])] for blk in blocks])
    return StateSpace(amat, bmat, cmat, dmat, tuple(nks))


@dataclass(frozen=True)
class StateSpaceEstimate:
    """Result of :func:`gdm_estimate` / :func:`akf_estimate`.

    Attributes
    ----------
    u : ndarray, shape (n_samples,)
        Estimated input aligned with ``y`` (its last ``max(nk)`` samples are held).
    x : ndarray, shape (n_samples, n)
        Estimated state of the realisation.
    gain : ndarray
        The steady-state gain used (GDM: ``L`` of ``x⁺ = (A − LC)x + Ly``; AKF: Kalman gain).
    method : str
        ``"gdm"``, ``"akf"`` or ``"akf-rts"``.
    """

    u: FloatArray
    x: FloatArray
    gain: FloatArray
    method: str


@numba.njit(cache=True)
def _lti(phi: FloatArray, gam: FloatArray, v: FloatArray) -> FloatArray:  # pragma: no cover
    """States of x[k+1] = Φ x[k] + Γ v[k], x[0] = 0; returns x[0..N−1]."""
    n_s = phi.shape[0]
    n_v = gam.shape[1]
    n_t = v.shape[0]
    x = np.zeros((n_t, n_s))
    cur = np.zeros(n_s)
    nxt = np.zeros(n_s)
    for k in range(n_t):
        # explicit loops: for a handful of states they beat a BLAS call per sample
        for i in range(n_s):
            x[k, i] = cur[i]
        for i in range(n_s):
            acc = 0.0
            for j in range(n_s):
                acc += phi[i, j] * cur[j]
            for j in range(n_v):
                acc += gam[i, j] * v[k, j]
            nxt[i] = acc
        for i in range(n_s):
            cur[i] = nxt[i]
    return x


def _advance(y: FloatArray, nk: tuple[int, ...]) -> FloatArray:
    out = np.zeros_like(y)
    for c, k in enumerate(nk):
        out[: y.shape[0] - k, c] = y[k:, c]
        if k:
            out[y.shape[0] - k :, c] = y[-1, c] if y.shape[0] > k else 0.0
    return out


def _hold_tail(u: FloatArray, k: int) -> FloatArray:
    if 0 < k < u.size:
        u[u.size - k :] = u[u.size - k - 1]
    return u


def _prepare(
    models: Sequence[tuple[ArrayLike, ArrayLike]], y: ArrayLike
) -> tuple[StateSpace, FloatArray]:
    ss = realise(models)
    yy = as_channels(y, "y", min_len=2)
    if yy.shape[1] != ss.C.shape[0]:
        raise InputError(f"y has {yy.shape[1]} channel(s) but {ss.C.shape[0]} model(s) were given")
    return ss, _advance(yy, ss.nk)


def _noise(r: float | ArrayLike, n_ch: int, name: str) -> FloatArray:
    arr = np.atleast_1d(np.array(r, dtype=np.float64))
    if arr.size == 1:
        arr = np.full(n_ch, float(arr[0]))
    if arr.shape != (n_ch,) or not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
        raise InputError(f"{name} must be > 0, a number or one per channel ({n_ch}), got {r!r}")
    return np.diag(arr)


def gdm_estimate(
    models: Sequence[tuple[ArrayLike, ArrayLike]],
    y: ArrayLike,
    *,
    r: float | ArrayLike = 1.0,
    q: float = 1e-9,
    max_iter: int = 10000,
) -> StateSpaceEstimate:
    """Gillijns–De Moor joint input–state estimate (steady-state gains, feedthrough form).

    Parameters
    ----------
    models : sequence of (b, a)
        Direct models from the one input to each response channel.
    y : array_like, shape (n_samples,) or (n_samples, n_ch)
        Responses.
    r : float or array_like
        Measurement-noise variance, one value or one per channel (relative weights).
    q : float
        Process-noise variance per state (``Q = q·I``).
    max_iter : int
        Iterations allowed for the covariance recursion to reach its fixed point.
    """
    ss, yy = _prepare(models, y)
    n, n_ch = ss.A.shape[0], ss.C.shape[0]
    rm = _noise(r, n_ch, "r")
    qm = positive(q, "q") * np.eye(n)
    a, bm, c, d = ss.A, ss.B, ss.C, ss.D
    unstable = InputError(
        "the Gillijns–De Moor estimator is unstable for these models (an invariant zero "
        "outside the unit circle: a non-minimum-phase model); use akf_estimate or "
        "tikhonov_deconvolve"
    )
    try:
        with np.errstate(all="ignore"):
            p = _gdm_covariance(a, bm, c, d, rm, qm, int(max_iter))
            rt = c @ p @ c.T + rm
            ri = np.linalg.inv(rt)
            m = np.linalg.solve(d.T @ ri @ d, d.T @ ri)
    except np.linalg.LinAlgError as err:
        raise unstable from err
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(m))):
        raise unstable
    k = p @ c.T @ ri
    gain = a @ k @ (np.eye(n_ch) - d @ m) + bm @ m
    phi = a - gain @ c
    if np.max(np.abs(np.linalg.eigvals(phi)), initial=0.0) >= 1.0:
        raise unstable
    x = _lti(np.ascontiguousarray(phi), np.ascontiguousarray(gain), yy)
    u = ((yy - x @ c.T) @ m.T)[:, 0]
    return StateSpaceEstimate(_hold_tail(u, max(ss.nk)), x, gain, "gdm")


def _gdm_covariance(
    a: FloatArray,
    bm: FloatArray,
    c: FloatArray,
    d: FloatArray,
    rm: FloatArray,
    qm: FloatArray,
    max_iter: int,
) -> FloatArray:
    """Fixed point of the Gillijns–De Moor predicted-state covariance recursion."""
    p = np.eye(a.shape[0])
    ab = np.hstack([a, bm])
    for _ in range(max_iter):
        rt = c @ p @ c.T + rm
        ri = np.linalg.inv(rt)
        pd = np.linalg.inv(d.T @ ri @ d)
        k = p @ c.T @ ri
        pf = p - k @ (rt - d @ pd @ d.T) @ k.T
        pxd = -k @ d @ pd
        p_new = ab @ np.block([[pf, pxd], [pxd.T, pd]]) @ ab.T + qm
        p_new = 0.5 * (p_new + p_new.T)
        if not np.all(np.isfinite(p_new)):
            return p_new
        done = np.max(np.abs(p_new - p)) <= 1e-12 * max(1.0, float(np.max(np.abs(p))))
        p = p_new
        if done:
            break
    return p


def akf_estimate(
    models: Sequence[tuple[ArrayLike, ArrayLike]],
    y: ArrayLike,
    *,
    q_input: float,
    r: float | ArrayLike,
    q: float = 1e-12,
    smooth: bool = True,
) -> StateSpaceEstimate:
    r"""Augmented Kalman filter (random-walk input), optionally with the RTS smoother.

    Augmented state ``z = [x; d]``: ``z_{k+1} = [[A, B], [0, 1]] z_k + [w; η]``,
    ``y'_k = [C, D] z_k + v_k``. Steady-state gains from the discrete Riccati equation.

    Parameters
    ----------
    models : sequence of (b, a)
        Direct models from the one input to each response channel.
    y : array_like, shape (n_samples,) or (n_samples, n_ch)
        Responses.
    q_input : float
        Variance of the input's random-walk step per sample (larger: faster, noisier).
    r : float or array_like
        Measurement-noise variance (one, or one per channel).
    q : float
        Process-noise variance per model state.
    smooth : bool
        Run the steady-state Rauch–Tung–Striebel smoother backwards (batch).
    """
    ss, yy = _prepare(models, y)
    n, n_ch = ss.A.shape[0], ss.C.shape[0]
    rm = _noise(r, n_ch, "r")
    aa = np.block([[ss.A, ss.B], [np.zeros((1, n)), np.ones((1, 1))]])
    ca = np.hstack([ss.C, ss.D])
    qa = np.diag(np.concatenate([np.full(n, positive(q, "q")), [positive(q_input, "q_input")]]))
    p = solve_discrete_are(aa.T, ca.T, qa, rm)  # predicted covariance
    k = p @ ca.T @ np.linalg.inv(ca @ p @ ca.T + rm)
    na = n + 1
    # predicted z⁺ = A(I − KC) z + A K y; filtered z = (I − KC) z_pred + K y
    ikc = np.eye(na) - k @ ca
    zp = _lti(np.ascontiguousarray(aa @ ikc), np.ascontiguousarray(aa @ k), yy)
    zf = zp @ ikc.T + yy @ k.T
    method = "akf"
    if smooth:
        pf = ikc @ p
        j = pf @ aa.T @ np.linalg.inv(p)
        # z_s[k] = (I − J A) z_f[k] + J z_s[k+1], backwards from z_s[N−1] = z_f[N−1]
        zf = _smooth_backward(
            np.ascontiguousarray(j), np.ascontiguousarray(np.eye(na) - j @ aa), zf
        )
        method = "akf-rts"
    u = np.ascontiguousarray(zf[:, n])
    return StateSpaceEstimate(_hold_tail(u, max(ss.nk)), zf[:, :n], k, method)


@numba.njit(cache=True)
def _smooth_backward(
    j: FloatArray, gam: FloatArray, zf: FloatArray
) -> FloatArray:  # pragma: no cover
    n_t, n_s = zf.shape
    zs = np.empty_like(zf)
    zs[n_t - 1] = zf[n_t - 1]
    for k in range(n_t - 2, -1, -1):
        for i in range(n_s):
            acc = 0.0
            for m in range(n_s):
                acc += gam[i, m] * zf[k, m] + j[i, m] * zs[k + 1, m]
            zs[k, i] = acc
    return zs

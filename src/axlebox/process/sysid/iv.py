"""Instrumental-variable estimation of ARX-structured models: ``iv4`` (Ljung §15.3).

Four stages, as MATLAB ``iv4``:

1. ARX least squares → ``A₁, B₁``.
2. Instruments ``x = B₁/A₁·u`` (noise-free output estimate): IV estimate → ``A₂, B₂``.
3. AR model ``L`` (order ``na + Σnb``) of the equation error ``A₂·y − B₂·u``.
4. Prefilter ``y, u`` and instruments ``x = B₂/A₂·u`` by ``L``; IV estimate → ``A, B``.

IV is consistent for the dynamics ``B/A`` under coloured noise (unlike ARX), which is why it
initialises :func:`~axlebox.process.sysid.pem.oe` and :func:`~axlebox.process.sysid.pem.bj`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray
from scipy.signal import lfilter

from axlebox.errors import OrderError
from axlebox.process.arrays import as_inputs, as_output, check_order, per_input
from axlebox.process.sysid._lagged import check_excitation
from axlebox.process.sysid.arx import estimated_model, regressors, solve_qr, start_index
from axlebox.process.sysid.polymodel import PolyModel, bfilter
from axlebox.process.sysid.stability import stabilize

__all__ = ["iv4"]

FloatArray = NDArray[np.float64]


def _iv_solve(phi: FloatArray, zeta: FloatArray, target: FloatArray, what: str) -> FloatArray:
    m = zeta.T @ phi
    rhs = zeta.T @ target
    scale = np.sqrt(np.abs(np.diag(m))) + np.finfo(float).tiny
    ms = m / np.outer(scale, scale)
    try:
        sol = scipy.linalg.solve(ms, rhs / scale, check_finite=False)
    except np.linalg.LinAlgError as err:
        raise OrderError(f"{what}: instrument correlation matrix is singular") from err
    return sol / scale


def _split(theta: FloatArray, na: int) -> tuple[FloatArray, FloatArray]:
    return np.concatenate([[1.0], theta[:na]]), theta[na:]


def _simulated(
    a: FloatArray, theta_b: FloatArray, u: FloatArray, nb: Sequence[int], nk: Sequence[int]
) -> FloatArray:
    a_s = stabilize(a)
    x = np.zeros(u.shape[0])
    pos = 0
    for i, (b, k) in enumerate(zip(nb, nk, strict=True)):
        bi = np.concatenate([np.zeros(k), theta_b[pos : pos + b]])
        pos += b
        x += bfilter(bi, a_s, u[:, i])
    return x


def _instruments(
    x: FloatArray, u: FloatArray, na: int, nb: Sequence[int], nk: Sequence[int], start: int
) -> FloatArray:
    return regressors(x, u, na, nb, nk, start).phi


def iv4(
    y: ArrayLike,
    u: ArrayLike,
    na: int,
    nb: int | Sequence[int],
    nk: int | Sequence[int],
    *,
    Ts: float = 1.0,
) -> PolyModel:
    """ARX-structured model ``A·y = Σ Bᵢ·uᵢ(t − nkᵢ) + v`` by four-stage instrumental variables.

    Parameters
    ----------
    y : array_like, shape (n_samples,)
    u : array_like, shape (n_samples,) or (n_samples, n_inputs)
    na : int
        Order of A.
    nb, nk : int or sequence of int
        B coefficients and delay per input.
    Ts : float, keyword-only
        Sample time in s.

    Returns
    -------
    PolyModel
        ``structure="arx"`` model whose ``B/A`` is consistent under coloured noise; the report's
        loss is that of the equation error ``A·y − B·u``.
    """
    yy = as_output(y)
    uu = as_inputs(u, yy.size)
    nu = uu.shape[1]
    na_ = check_order(na, "na")
    nb_ = per_input(nb, nu, "nb")
    nk_ = per_input(nk, nu, "nk")
    check_excitation(uu, nb_)
    d = na_ + sum(nb_)
    if d == 0:
        raise OrderError("iv4 needs at least one parameter (na + sum(nb) > 0)")
    nl = d
    start = start_index(na_, nb_, nk_)
    n_used = yy.size - start
    if n_used <= 2 * d + nl:
        raise OrderError(
            f"iv4(na={na_}, nb={list(nb_)}) needs more than {start + 2 * d + nl} samples, "
            f"got {yy.size}"
        )
    what = f"iv4(na={na_}, nb={list(nb_)})"
    reg = regressors(yy, uu, na_, nb_, nk_, start)
    theta, _ = solve_qr(reg.phi, reg.target, what)
    if na_ > 0:
        # stage 2: instruments from the noise-free simulated output
        a1, b1 = _split(theta, na_)
        x = _simulated(a1, b1, uu, nb_, nk_)
        zeta = _instruments(x, uu, na_, nb_, nk_, start)
        theta = _iv_solve(reg.phi, zeta, reg.target, what)
        # stage 3: AR model of the equation error
        w = np.zeros(yy.size)
        w[start:] = reg.target - reg.phi @ theta
        ar = regressors(w, np.zeros((yy.size, 0)), nl, (), (), start + nl)
        l_theta, _ = solve_qr(ar.phi, ar.target, f"{what} noise AR({nl})")
        lpoly = np.concatenate([[1.0], l_theta])
        # stage 4: prefiltered IV
        a2, b2 = _split(theta, na_)
        x2 = _simulated(a2, b2, uu, nb_, nk_)
        yf = lfilter(lpoly, [1.0], yy)
        uf = lfilter(lpoly, [1.0], uu, axis=0)
        xf = lfilter(lpoly, [1.0], x2)
        s4 = start + nl
        reg_f = regressors(yf, uf, na_, nb_, nk_, s4)
        zeta_f = _instruments(xf, uf, na_, nb_, nk_, s4)
        theta = _iv_solve(reg_f.phi, zeta_f, reg_f.target, what)
    return estimated_model(theta, reg, yy, uu, na_, nb_, nk_, Ts=Ts, method="iv4")

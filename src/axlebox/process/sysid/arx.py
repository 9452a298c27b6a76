"""ARX by QR least squares: ``A(q)·y(t) = Σᵢ Bᵢ(q)·uᵢ(t − nkᵢ) + e(t)``.

The regression runs over ``t = n₀ .. N−1`` with ``n₀ = max(na, max(nkᵢ + nbᵢ − 1))`` so that no
unknown initial value enters (MATLAB ``arx``). The regressor is column-equilibrated before the
QR factorisation; a numerically rank-deficient regressor (input not persistently exciting,
duplicated inputs) raises :class:`~axlebox.errors.OrderError` instead of returning garbage.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from axlebox.errors import OrderError
from axlebox.process.arrays import as_inputs, as_output, check_order, per_input
from axlebox.process.sysid._lagged import check_excitation
from axlebox.process.sysid.criteria import fit_percent
from axlebox.process.sysid.polymodel import PolyModel
from axlebox.process.sysid.report import make_report, safe_fit

__all__ = ["RANK_RTOL", "arx"]

FloatArray = NDArray[np.float64]

#: Relative size of the smallest |R_ii| (equilibrated regressor) below which it is rank deficient.
RANK_RTOL = 1e-9


@dataclass(frozen=True)
class _Regression:
    phi: FloatArray
    target: FloatArray
    start: int


def regressors(
    y: FloatArray, u: FloatArray, na: int, nb: Sequence[int], nk: Sequence[int], start: int
) -> _Regression:
    """ARX regressor ``[−y(t−1..na), uᵢ(t−nkᵢ .. t−nkᵢ−nbᵢ+1)…]`` for ``t >= start``."""
    n = y.shape[0]
    phi = np.empty((n - start, na + sum(nb)))
    for j in range(na):
        np.negative(y[start - 1 - j : n - 1 - j], out=phi[:, j])
    col = na
    for i, (b, k) in enumerate(zip(nb, nk, strict=True)):
        ui = u[:, i]
        for j in range(k, k + b):
            phi[:, col] = ui[start - j : n - j]
            col += 1
    return _Regression(phi=phi, target=y[start:], start=start)


def start_index(na: int, nb: Sequence[int], nk: Sequence[int]) -> int:
    """First sample whose regressor needs no value before t = 0."""
    lags = [na] + [k + b - 1 for b, k in zip(nb, nk, strict=True) if b > 0]
    return max(0, *lags)


def solve_qr(phi: FloatArray, target: FloatArray, what: str) -> tuple[FloatArray, FloatArray]:
    """Least squares by equilibrated QR; returns ``(theta, inv(phi'phi))``.

    One triangular factor of ``[phi/scale, target]`` (no Q is formed): ``θ`` from its leading
    block and ``Qᵀy`` column. Raises OrderError when the regressor is numerically rank deficient.
    """
    scale = np.linalg.norm(phi, axis=0)
    zero = np.flatnonzero(scale == 0.0)
    if zero.size:
        raise OrderError(
            f"{what}: regressor column(s) {zero.tolist()} are identically zero; "
            "the data cannot support these orders"
        )
    d = phi.shape[1]
    z = np.empty((phi.shape[0], d + 1))
    np.divide(phi, scale, out=z[:, :d])
    z[:, d] = target
    r_aug = scipy.linalg.qr(z, mode="r", overwrite_a=True, check_finite=False)[0]
    r = r_aug[:d, :d]
    diag = np.abs(np.diag(r))
    if diag.min() < RANK_RTOL * diag.max():
        raise OrderError(
            f"{what}: regressor matrix is rank deficient (|R_min|/|R_max| = "
            f"{diag.min() / diag.max():.1e}); the input is not persistently exciting of this "
            "order, or inputs are collinear; lower nb/na or use a richer input"
        )
    theta_s = scipy.linalg.solve_triangular(r, r_aug[:d, d], check_finite=False)
    rinv = scipy.linalg.solve_triangular(r, np.eye(d), check_finite=False)
    inv_gram = (rinv @ rinv.T) / np.outer(scale, scale)
    return theta_s / scale, inv_gram


def arx(
    y: ArrayLike,
    u: ArrayLike,
    na: int,
    nb: int | Sequence[int],
    nk: int | Sequence[int],
    *,
    Ts: float = 1.0,
    input_names: Sequence[str] | None = None,
    output_name: str | None = None,
) -> PolyModel:
    """Estimate an ARX model by QR least squares.

    ``A(q)·y(t) = Σᵢ Bᵢ(q)·uᵢ(t − nkᵢ) + e(t)`` with ``A = 1 + a₁q⁻¹ + … + a_na q⁻ⁿᵃ`` and
    ``Bᵢ = q^−nkᵢ (b₀ + … + b_{nbᵢ−1} q^{−nbᵢ+1})``; ``θ = argmin Σ e(t)²`` over
    ``t = n₀ .. N−1``.

    Parameters
    ----------
    y : array_like, shape (n_samples,)
        Output.
    u : array_like, shape (n_samples,) or (n_samples, n_inputs)
        Input(s).
    na : int
        Order of A.
    nb, nk : int or sequence of int
        Number of B coefficients and delay per input.
    Ts : float, keyword-only
        Sample time in s.
    input_names, output_name : keyword-only, optional
        Signal names stored in the model.

    Returns
    -------
    PolyModel
        With ``covariance = V·(ΦᵀΦ)⁻¹`` and a :class:`FitReport`.

    Raises
    ------
    InputError
        Bad shapes, NaN, constant input.
    OrderError
        Negative orders, too few samples, rank-deficient regressor.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> u = rng.standard_normal(500)
    >>> y = np.zeros(500)
    >>> for t in range(1, 500):
    ...     y[t] = 0.8 * y[t - 1] + u[t - 1]
    >>> m = arx(y, u, 1, 1, 1)
    >>> np.round(m.A, 6).tolist(), np.round(m.B, 6).tolist()
    ([1.0, -0.8], [0.0, 1.0])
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
        raise OrderError("arx needs at least one parameter (na + sum(nb) > 0)")
    start = start_index(na_, nb_, nk_)
    n_used = yy.size - start
    if n_used <= d:
        raise OrderError(
            f"arx(na={na_}, nb={list(nb_)}, nk={list(nk_)}) needs more than {start + d} samples "
            f"({d} parameters after {start} start-up samples), got {yy.size}"
        )
    reg = regressors(yy, uu, na_, nb_, nk_, start)
    theta, inv_gram = solve_qr(reg.phi, reg.target, f"arx(na={na_}, nb={list(nb_)})")
    model = estimated_model(theta, reg, yy, uu, na_, nb_, nk_, Ts=Ts, method="arx")
    assert model.noise_variance is not None
    return model.replace(
        covariance=model.noise_variance * inv_gram,
        input_names=None if input_names is None else tuple(input_names),
        output_name=output_name,
    )


def estimated_model(
    theta: FloatArray,
    reg: _Regression,
    y: FloatArray,
    u: FloatArray,
    na: int,
    nb: Sequence[int],
    nk: Sequence[int],
    *,
    Ts: float,
    method: str,
) -> PolyModel:
    """The ARX-structured model of an estimate ``theta`` (least squares or instrumental
    variables) on the regression ``reg``, with its noise variance (the one-step prediction
    errors' mean square) and its fit report."""
    e = reg.target - reg.phi @ theta
    n_used = e.size
    loss = float(e @ e) / n_used
    model = model_from_theta(theta, na, nb, nk, Ts=Ts, structure="arx")
    rep = make_report(
        method=method,
        loss=loss,
        n_samples=n_used,
        n_params=theta.size,
        fit=safe_fit(y, lambda: model.simulate(u)),
        fit_prediction=fit_percent(reg.target, reg.target - e),
        initial="drop",
    )
    return model.replace(noise_variance=loss, report=rep)


def model_from_theta(
    theta: FloatArray,
    na: int,
    nb: Sequence[int],
    nk: Sequence[int],
    *,
    Ts: float,
    structure: str,
) -> PolyModel:
    """ARX-ordered parameter vector ``[a, b₁, b₂, …]`` to a :class:`PolyModel`."""
    a = np.concatenate([[1.0], theta[:na]])
    rows = []
    pos = na
    for b, k in zip(nb, nk, strict=True):
        rows.append(np.concatenate([np.zeros(k), theta[pos : pos + b]]))
        pos += b
    return PolyModel(A=a, B=rows, nk=tuple(nk), Ts=Ts, structure=structure)

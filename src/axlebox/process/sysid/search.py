"""Order search: all candidates on one common sample count, pluggable criterion.

* :func:`arx_search` — every ARX structure of a grid ``na × nb × nk`` from **one** QR
  factorisation of the widest regressor ``Z = [−y(t−1..na_max), u(t−nk_min .. t−nk_max−nb_max+1),
  y(t)]``. For each ``(nk, na)`` the needed columns of ``R`` are re-triangularised (a small
  ``m × m`` QR) and the last column gives the loss of **every** ``nb`` at once:
  ``RSS(na, nb) = Σ_{j ≥ na+nb} r_j²``. All candidates share ``t = n₀ .. N−1`` with
  ``n₀ = max(na_max, nk_max + nb_max − 1)``.
* :func:`pem_search` — a grid over any PEM-family structure, optionally coarse-to-fine; every
  candidate uses all ``N`` samples (zero initial conditions), so ``N`` is common too.

A criterion is a name from :data:`~axlebox.process.sysid.criteria.CRITERIA` (``"fpe"``,
``"aic"``, ``"aicc"``, ``"bic"``), ``"fit"`` (simulation fit % on validation data, higher is
better, stored negated), or any callable ``f(model) -> float`` where lower is better — e.g. the
fit of the input reconstructed by inverting the model (the paper's main criterion).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from axlebox.errors import InputError, OrderError
from axlebox.process.arrays import as_inputs, as_output
from axlebox.process.sysid._lagged import check_excitation, lagged
from axlebox.process.sysid.arx import arx, model_from_theta
from axlebox.process.sysid.criteria import CRITERIA, fit_percent
from axlebox.process.sysid.pem import ESTIMATORS
from axlebox.process.sysid.polymodel import PolyModel

__all__ = [
    "ORDER_NAMES",
    "Candidate",
    "SearchResult",
    "arx_search",
    "delay_estimate",
    "pem_search",
]

FloatArray = NDArray[np.float64]
Criterion = str | Callable[[PolyModel], float]

_LOG2PI_1 = float(np.log(2.0 * np.pi) + 1.0)

#: Order names of each structure, in the positional order of its estimator.
ORDER_NAMES: dict[str, tuple[str, ...]] = {
    "arx": ("na", "nb", "nk"),
    "armax": ("na", "nb", "nc", "nk"),
    "oe": ("nb", "nf", "nk"),
    "bj": ("nb", "nc", "nd", "nf", "nk"),
    "ararx": ("na", "nb", "nd", "nk"),
    "pem": ("na", "nb", "nc", "nd", "nf", "nk"),
}

# vectorised twins of criteria.CRITERIA (tested equal), over arrays of V and d
_VECTOR: dict[str, Callable[[FloatArray, FloatArray, int], FloatArray]] = {
    "fpe": lambda v, d, n: np.where(d < n, v * (1 + d / n) / np.maximum(1 - d / n, 1e-300), np.inf),
    "aic": lambda v, d, n: n * np.log(v) + 2 * d + n * _LOG2PI_1,
    "aicc": lambda v, d, n: np.where(
        n - d - 1 > 0,
        n * np.log(v) + 2 * d + n * _LOG2PI_1 + 2 * d * (d + 1) / np.maximum(n - d - 1, 1),
        np.inf,
    ),
    "bic": lambda v, d, n: n * np.log(v) + d * np.log(n) + n * _LOG2PI_1,
}


@dataclass(frozen=True)
class Candidate:
    """One evaluated structure."""

    orders: dict[str, int]
    loss: float
    n_params: int
    value: float


@dataclass(frozen=True, eq=False)
class SearchResult:
    """All candidates (best first), the best one refitted, and the common sample count.

    The table is kept as arrays (``orders`` has one column per name in ``names``); use
    :attr:`candidates` or :meth:`table` to read it.
    """

    structure: str
    criterion: str
    n_samples: int
    names: tuple[str, ...]
    orders: NDArray[np.int64]
    loss: FloatArray
    n_params: NDArray[np.int64]
    value: FloatArray
    model: PolyModel

    def _candidate(self, i: int) -> Candidate:
        return Candidate(
            orders={k: int(v) for k, v in zip(self.names, self.orders[i], strict=True)},
            loss=float(self.loss[i]),
            n_params=int(self.n_params[i]),
            value=float(self.value[i]),
        )

    @property
    def best(self) -> Candidate:
        """The candidate with the lowest criterion value (fewest parameters on ties)."""
        return self._candidate(0)

    @property
    def candidates(self) -> tuple[Candidate, ...]:
        """Every candidate, best first."""
        return tuple(self._candidate(i) for i in range(self.loss.size))

    def table(self) -> dict[str, NDArray[Any]]:
        """Columns (orders, loss, n_params, value) as arrays, best first."""
        out: dict[str, NDArray[Any]] = {k: self.orders[:, j] for j, k in enumerate(self.names)}
        out["loss"] = self.loss
        out["n_params"] = self.n_params
        out["value"] = self.value
        return out


def _ranked(
    structure: str,
    criterion: str,
    n: int,
    names: tuple[str, ...],
    orders: NDArray[np.int64],
    loss: FloatArray,
    value: FloatArray,
    n_params: NDArray[np.int64],
    model: Callable[[dict[str, int]], PolyModel],
) -> SearchResult:
    idx = np.lexsort((n_params, value))
    best = {k: int(v) for k, v in zip(names, orders[idx[0]], strict=True)}
    return SearchResult(
        structure=structure,
        criterion=criterion,
        n_samples=n,
        names=names,
        orders=orders[idx],
        loss=loss[idx],
        n_params=n_params[idx],
        value=value[idx],
        model=model(best),
    )


def _ints(values: Iterable[int] | int, name: str) -> list[int]:
    vals = [values] if isinstance(values, int | np.integer) else list(values)
    if not vals or any(
        isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 0 for v in vals
    ):
        raise OrderError(f"{name} must be a non-empty range of integers >= 0, got {vals!r}")
    return sorted({int(v) for v in vals})


def _criterion_name(criterion: Criterion) -> str:
    if callable(criterion):
        return getattr(criterion, "__name__", "custom")
    if criterion == "fit" or criterion in CRITERIA:
        return criterion
    raise InputError(
        f"criterion must be one of {[*CRITERIA, 'fit']} or a callable f(model) -> float, "
        f"got {criterion!r}"
    )


def _validation_fit(
    validation: tuple[ArrayLike, ArrayLike] | None,
) -> Callable[[PolyModel], float]:
    if validation is None:
        raise InputError("criterion='fit' needs validation=(y_val, u_val)")
    yv = as_output(validation[0], "y_val")
    uv = as_inputs(validation[1], yv.size, "u_val")

    def negative_fit(model: PolyModel) -> float:
        return -fit_percent(yv, model.simulate(uv))

    return negative_fit


def arx_search(
    y: ArrayLike,
    u: ArrayLike,
    *,
    na: Iterable[int] | int = range(0, 11),
    nb: Iterable[int] | int = range(1, 11),
    nk: Iterable[int] | int = range(0, 4),
    criterion: Criterion = "aic",
    validation: tuple[ArrayLike, ArrayLike] | None = None,
    Ts: float = 1.0,
) -> SearchResult:
    """Search ARX orders ``na × nb × nk`` with one QR factorisation (MATLAB ``arxstruc``).

    Parameters
    ----------
    y : array_like, shape (n_samples,)
    u : array_like, shape (n_samples,)
        One input (the fast path is single-input).
    na, nb, nk : iterable of int or int, keyword-only
        Candidate orders (``nk`` from a priori delay bounds).
    criterion : str or callable
        ``"fpe"``, ``"aic"``, ``"aicc"``, ``"bic"``, ``"fit"`` (needs ``validation``) or
        ``f(model) -> float`` (lower is better; called once per candidate).
    validation : (y_val, u_val), optional
        Validation record for ``criterion="fit"``.
    Ts : float
        Sample time of the returned model.

    Returns
    -------
    SearchResult
        Candidates sorted by criterion on the common ``N``; ``model`` is the best structure
        refitted by :func:`~axlebox.process.sysid.arx.arx` on the same data.
    """
    yy = as_output(y)
    uu = as_inputs(u, yy.size)
    if uu.shape[1] != 1:
        raise InputError(
            f"arx_search takes one input, got u with shape {uu.shape}; use pem_search "
            "with structure='arx' for several"
        )
    name = _criterion_name(criterion)
    na_l, nb_l, nk_l = _ints(na, "na"), _ints(nb, "nb"), _ints(nk, "nk")
    if max(nb_l) > 0:
        check_excitation(uu, (max(nb_l),))
    na_max, nb_max, nk_min, nk_max = max(na_l), max(nb_l), min(nk_l), max(nk_l)
    start = max(na_max, nk_max + nb_max - 1, 0)
    n = yy.size - start
    if n <= na_max + nb_max + 1:
        raise OrderError(
            f"arx_search up to na={na_max}, nb={nb_max}, nk={nk_max} needs more than "
            f"{start + na_max + nb_max + 1} samples, got {yy.size}"
        )
    n_u = nk_max + nb_max - nk_min
    z = np.hstack(
        [
            -lagged(yy, range(1, na_max + 1), start),
            lagged(uu[:, 0], range(nk_min, nk_min + n_u), start),
            yy[start:, None],
        ]
    )
    # equilibrate the regressor columns (not y): rank tests are then scale-free
    scale = np.linalg.norm(z, axis=0)
    scale[scale == 0.0] = 1.0
    scale[-1] = 1.0
    r_full = scipy.linalg.qr(z / scale, mode="r", check_finite=False)[0]
    ycol = z.shape[1] - 1

    score: Callable[[PolyModel], float] | None = None
    if name == "fit":
        score = _validation_fit(validation)
    elif callable(criterion):
        score = criterion

    geqrf = scipy.linalg.get_lapack_funcs("geqrf", (r_full,))
    nb_arr = np.asarray(nb_l)
    blocks: list[FloatArray] = []  # rows of (na, nb, nk, loss, value)
    for k in nk_l:
        for a in na_l:
            cols = list(range(a)) + [na_max + (k - nk_min) + j for j in range(nb_max)] + [ycol]
            qr = geqrf(np.asfortranarray(r_full[:, cols]))[0]  # R in the upper triangle
            m_all = len(cols) - 1
            r_y = qr[: m_all + 1, -1]
            rss_tail = np.cumsum((r_y**2)[::-1])[::-1]  # rss_tail[m] = Σ_{j>=m} r_j²
            diag = np.abs(np.diag(qr)[:m_all])
            ok = np.ones(nb_arr.size, dtype=bool)
            if k != nk_l[0]:
                ok &= nb_arr > 0  # nb = 0 does not depend on nk
            ok &= a + nb_arr > 0
            m = a + nb_arr
            if diag.size:
                # rank test on the prefix of m columns: min |R_ii| against max |R_ii|
                dmin = np.minimum.accumulate(diag)
                dmax = np.maximum.accumulate(diag)
                mi = np.clip(m - 1, 0, diag.size - 1)
                ok &= (m == 0) | (dmin[mi] >= 1e-9 * dmax[mi])
            if not ok.any():
                continue
            mm = m[ok]
            block = np.empty((mm.size, 5))
            block[:, 0] = a
            block[:, 1] = nb_arr[ok]
            block[:, 2] = k
            block[:, 3] = np.maximum(rss_tail[mm] / n, np.finfo(float).tiny)
            block[:, 4] = np.nan
            if score is not None:
                rs = np.triu(qr[:m_all, :m_all])
                for row, mj in zip(block, mm, strict=True):
                    b = int(row[1])
                    theta = scipy.linalg.solve_triangular(rs[:mj, :mj], r_y[:mj])
                    theta = theta / scale[cols[:mj]]
                    # columns were [y-lags(a), u-lags(nb_max)]: the first b u-lags are used
                    model = model_from_theta(theta, a, (b,), (k,), Ts=Ts, structure="arx")
                    row[4] = float(score(model))
            blocks.append(block)
    if not blocks:
        raise OrderError("arx_search: no candidate could be estimated (all rank deficient)")
    arr = np.vstack(blocks)
    d = (arr[:, 0] + arr[:, 1]).astype(np.int64)
    if score is None:
        arr[:, 4] = _VECTOR[name](arr[:, 3], d.astype(float), n)
    return _ranked(
        "arx",
        name,
        n,
        ("na", "nb", "nk"),
        arr[:, :3].astype(np.int64),
        arr[:, 3],
        arr[:, 4],
        d,
        lambda o: arx(yy, uu, o["na"], o["nb"], o["nk"], Ts=Ts),
    )


def delay_estimate(
    y: ArrayLike,
    u: ArrayLike,
    *,
    na: int = 2,
    nb: int = 2,
    nk: Iterable[int] = range(0, 11),
) -> int:
    """Input delay by ARX(na, nb, nk) over ``nk`` (MATLAB ``delayest``): the lowest loss wins.

    All delays have the same parameter count and share one sample range, so the loss decides.
    """
    res = arx_search(y, u, na=na, nb=nb, nk=nk, criterion="fpe")
    return int(res.best.orders["nk"])


def _grid(
    names: Sequence[str], grid: Mapping[str, Iterable[int] | int], step: int
) -> tuple[dict[str, list[int]], list[dict[str, int]]]:
    unknown = set(grid) - set(names)
    if unknown:
        raise OrderError(f"unknown order name(s) {sorted(unknown)}; this structure has {names}")
    missing = [k for k in names if k not in grid]
    if missing:
        raise OrderError(f"grid must give every order of the structure; missing {missing}")
    full = {k: _ints(grid[k], k) for k in names}
    coarse = {k: v[::step] if k != "nk" else v for k, v in full.items()}
    combos = [dict(zip(names, c, strict=True)) for c in itertools.product(*coarse.values())]
    return full, combos


def pem_search(
    y: ArrayLike,
    u: ArrayLike,
    structure: str,
    grid: Mapping[str, Iterable[int] | int],
    *,
    criterion: Criterion = "aic",
    validation: tuple[ArrayLike, ArrayLike] | None = None,
    step: int = 1,
    Ts: float = 1.0,
    **options: Any,
) -> SearchResult:
    """Grid (or coarse-to-fine) search over a PEM-family structure.

    Parameters
    ----------
    y, u : array_like
        Estimation data (as for the estimators).
    structure : {"armax", "oe", "bj", "ararx", "pem", "arx"}
        Which estimator (dispatched through :data:`~axlebox.process.sysid.pem.ESTIMATORS`).
    grid : mapping
        A range per order name of the structure (see :data:`ORDER_NAMES`), e.g.
        ``{"nb": range(1, 6), "nf": range(1, 6), "nk": [1, 2]}``. Without ``"nk"`` the delay
        is seeded by ARX (:func:`delay_estimate`, single input).
    criterion : str or callable
        As in :func:`arx_search`.
    validation : (y_val, u_val), optional
        For ``criterion="fit"``.
    step : int
        Coarse-to-fine: first every ``step``-th value of each order (all ``nk``), then every
        order within ``± step − 1`` of the coarse best.
    Ts : float
        Sample time.
    **options
        Passed to the estimator (``focus``, ``maxiter``, ``tol``).

    Returns
    -------
    SearchResult
        Every evaluated candidate, best first; ``model`` is the best estimated model.
    """
    table: dict[str, Callable[..., PolyModel]] = {"arx": arx, **ESTIMATORS}
    if structure not in table:
        raise InputError(f"structure must be one of {sorted(table)}, got {structure!r}")
    if isinstance(step, bool) or not isinstance(step, int) or step < 1:
        raise InputError(f"step must be an integer >= 1, got {step!r}")
    name = _criterion_name(criterion)
    yy = as_output(y)
    uu = as_inputs(u, yy.size)
    names = ORDER_NAMES[structure]
    if "nk" not in grid:
        grid = {**grid, "nk": [delay_estimate(yy, uu)]}
    full, combos = _grid(names, grid, step)
    fn = table[structure]
    score: Callable[[PolyModel], float] | None = None
    if name == "fit":
        score = _validation_fit(validation)
    elif callable(criterion):
        score = criterion
    info_crit = CRITERIA.get(name)
    n_common = yy.size

    seen: dict[tuple[int, ...], tuple[Candidate, PolyModel]] = {}

    def run(orders: dict[str, int]) -> None:
        key = tuple(orders[k] for k in names)
        if key in seen:
            return
        try:
            model = fn(yy, uu, *key, Ts=Ts, **options)
        except OrderError:
            return
        rep = model.report
        assert rep is not None
        if structure == "arx":
            # ARX drops start-up samples; compare on the common N with its loss on all samples
            e = model.residuals(yy, uu)
            loss = float(e @ e) / n_common
        else:
            loss = rep.loss
        loss = max(loss, np.finfo(float).tiny)
        value = (
            float(score(model))
            if score is not None
            else info_crit(  # type: ignore[misc]
                loss, model.n_params, n_common
            )
        )
        seen[key] = (Candidate(dict(orders), loss, model.n_params, value), model)

    for combo in combos:
        run(combo)
    if step > 1 and seen:
        best_key = min(seen, key=lambda k: seen[k][0].value)
        near = {k: [v for v in full[k] if abs(v - best_key[i]) < step] for i, k in enumerate(names)}
        for c in itertools.product(*near.values()):
            run(dict(zip(names, c, strict=True)))
    if not seen:
        raise OrderError(f"pem_search: no {structure} candidate could be estimated")
    cands = [c for c, _ in seen.values()]
    models = {tuple(c.orders[k] for k in names): m for c, m in seen.values()}
    return _ranked(
        structure,
        name,
        n_common,
        names,
        np.array([[c.orders[k] for k in names] for c in cands], dtype=np.int64),
        np.array([c.loss for c in cands]),
        np.array([c.value for c in cands]),
        np.array([c.n_params for c in cands], dtype=np.int64),
        lambda o: models[tuple(o[k] for k in names)],
    )

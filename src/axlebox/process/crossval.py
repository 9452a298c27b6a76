r"""Cross-validation by whole rides of the ridge-regularised multi-channel inverses.

Everything a fold needs is a sum of per-ride *sufficient statistics* — the Gram matrix
``ΦᵣᵀΦᵣ``, ``Φᵣᵀuᵣ``, column sums — so a feature matrix is built once per ride, never per fold,
and a held-out ride is scored without being reconstructed. One eigendecomposition of a fold's
standardised Gram matrix ``G = VΛVᵀ`` gives the ridge solution for every penalty:

.. math::

    θ(λ) = V\,\mathrm{diag}\big(1/(Λ + λN)\big)\,Vᵀ b,

and the Pearson correlation of the held-out ride's reconstruction ``Φθ`` with its input follows
from the ride's statistics (``θᵀΦᵀΦθ``, ``θᵀΦᵀu``, ``θᵀΣφ``). Column subsets of one Gram matrix
are the Gram matrices of the smaller feature sets (fewer lags, fewer feature kinds), so one
pass over the rides serves every candidate of a method.

Folds: leave-one-ride-out up to ``max_folds`` rides, else ``max_folds`` folds of whole rides
assigned round-robin by speed (each fold spans the speed range).
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray
from scipy import linalg

from axlebox.errors import InputError

__all__ = [
    "RIDGE_PATH",
    "FoldFit",
    "RideStats",
    "column_scale",
    "ride_folds",
    "ride_stats",
    "ridge_cv",
]

FloatArray = NDArray[np.float64]

#: The regularisation path: 10 decades, three values per decade (λ in ``‖Φθ − u‖² + λN‖θ‖²``
#: with standardised columns).
RIDGE_PATH = tuple(float(x) for x in np.logspace(-9, 1, 31))


def ride_folds(speeds: Sequence[float], *, max_folds: int = 5) -> tuple[tuple[int, ...], ...]:
    """Held-out ride indices per fold: one ride each up to ``max_folds`` rides, else
    ``max_folds`` folds dealt round-robin in order of speed."""
    n = len(speeds)
    if n < 2:
        raise InputError(f"cross-validation needs at least 2 rides, got {n}")
    if max_folds < 2:
        raise InputError(f"max_folds must be >= 2, got {max_folds}")
    if n <= max_folds:
        return tuple((i,) for i in range(n))
    order = np.argsort(np.asarray(speeds, dtype=np.float64), kind="stable")
    return tuple(tuple(sorted(int(i) for i in order[k::max_folds])) for k in range(max_folds))


@dataclass(frozen=True)
class RideStats:
    """One ride's sufficient statistics for one feature matrix Φ and several targets.

    Training sums use every row; scores use the rows ``keep`` (valid reference, away from
    the ride's ends), whose statistics carry a ``k`` prefix.
    """

    gram: FloatArray  # ΦᵀΦ
    s1: FloatArray  # Σφ
    s2: FloatArray  # Σφ²
    n: int
    rhs: Mapping[str, FloatArray]  # Φᵀ(u − ū_ride)
    usum: Mapping[str, float]  # Σu
    kgram: Mapping[str, FloatArray]  # Φ_kᵀΦ_k per target (shared where the masks agree)
    ks1: Mapping[str, FloatArray]
    kcross: Mapping[str, FloatArray]  # Φ_kᵀu_k
    kn: Mapping[str, int]
    ku1: Mapping[str, float]
    ku2: Mapping[str, float]


def _column_squares(x: FloatArray, columns: int = 64) -> FloatArray:
    """``(x * x).sum(axis=0)``, a few columns at a time (no second copy of a feature matrix;
    the same sums: the reduction runs down each column alike)."""
    out = np.empty(x.shape[1])
    for j in range(0, x.shape[1], columns):
        block = x[:, j : j + columns]
        out[j : j + columns] = (block * block).sum(axis=0)
    return out


#: Rows per window when a ride's statistics are summed from its lagged features
STATS_ROWS = 4096


def ride_stats(
    features: FloatArray | RowSource,
    targets: Mapping[str, tuple[FloatArray, NDArray[np.bool_]]],
    scored: Mapping[str, tuple[FloatArray | RowSource, FloatArray]] | None = None,
) -> RideStats:
    """The statistics of one ride.

    Parameters
    ----------
    features
        The ride's feature matrix Φ, (n, p); or what makes its rows on demand (its lagged base
        features, :class:`~axlebox.process.miso.LaggedFeatures`): then they are made and summed
        :data:`STATS_ROWS` at a time, the matrix never held (the same sums to rounding).
    targets
        Target name → (u, keep): the input to fit, (n,), and the rows that score it.
    scored
        Target name → (Φ', u'): score that target on other versions of both, e.g. band-passed
        by one linear filter (which commutes with the fit: ``filter(Φθ) = filter(Φ)θ``;
        :class:`~axlebox.process.fitbase.BandedLagged` makes such rows on demand).
    """
    n = features.shape[0]
    for name, (u, keep) in targets.items():
        if np.shape(u) != (n,) or keep.shape != (n,):
            raise InputError(f"target {name!r} must have shape ({n},), got {np.shape(u)}")
        if not np.isfinite(u).all():
            raise InputError(f"target {name!r} contains NaN or inf")
    step = max(n, 1) if isinstance(features, np.ndarray) else STATS_ROWS
    us_of = {name: np.asarray(u, dtype=np.float64) for name, (u, _) in targets.items()}
    ubar = {name: float(u.mean()) for name, u in us_of.items()}
    on = {
        name: (features, us_of[name])
        if scored is None or name not in scored
        else (scored[name][0], np.asarray(scored[name][1], dtype=np.float64))
        for name in targets
    }
    masks = {name: _mask_key(keep) for name, (_, keep) in targets.items()}
    sums: dict[Any, FloatArray] = {}  # the first window's as it is: one window, the whole's sums
    for a in range(0, max(n, 1), step):  # an empty ride: one empty window, zero sums
        rows = slice(a, min(a + step, n))
        phi_w = _rows(features, rows)
        gram_w = phi_w.T @ phi_w
        part: dict[Any, FloatArray] = {
            "gram": gram_w,
            "s1": phi_w.sum(axis=0),
            "s2": _column_squares(phi_w),
        }
        made: dict[int, tuple[FloatArray, FloatArray | None]] = {id(features): (phi_w, gram_w)}
        for name, u in us_of.items():
            part[("rhs", name)] = phi_w.T @ (u[rows] - ubar[name])
        for name, (phi, us) in on.items():
            keep = targets[name][1]
            if id(phi) not in made:
                made[id(phi)] = (_rows(phi, rows), None)
            p_w, g_w = made[id(phi)]
            key = (id(phi), masks[name])
            if ("kgram", key) not in part:
                k_w = keep[rows]
                dropped = p_w[~k_w]
                if dropped.shape[0] < k_w.shape[0] // 2:  # the whole less the dropped rows
                    if g_w is None:
                        g_w = p_w.T @ p_w
                        made[id(phi)] = (p_w, g_w)
                    part[("kgram", key)] = g_w - dropped.T @ dropped
                    part[("ks1", key)] = k_w.astype(np.float64) @ p_w
                else:
                    kept = p_w[k_w]
                    part[("kgram", key)] = kept.T @ kept
                    part[("ks1", key)] = kept.sum(axis=0)
            part[("kcross", name)] = p_w.T @ np.where(keep[rows], us[rows], 0.0)
        for k, v in part.items():
            sums[k] = v if k not in sums else sums[k] + v
    kgram: dict[str, FloatArray] = {}
    ks1: dict[str, FloatArray] = {}
    kcross: dict[str, FloatArray] = {}
    kn: dict[str, int] = {}
    ku1: dict[str, float] = {}
    ku2: dict[str, float] = {}
    for name, (phi, us) in on.items():
        keep = targets[name][1]
        key = (id(phi), masks[name])
        kgram[name], ks1[name] = sums[("kgram", key)], sums[("ks1", key)]
        kcross[name] = sums[("kcross", name)]
        uk = us[keep]
        kn[name] = int(keep.sum())
        ku1[name] = float(uk.sum())
        ku2[name] = float(uk @ uk)
    return RideStats(
        sums["gram"],
        sums["s1"],
        sums["s2"],
        n,
        {name: sums[("rhs", name)] for name in us_of},
        {name: float(u.sum()) for name, u in us_of.items()},
        kgram,
        ks1,
        kcross,
        kn,
        ku1,
        ku2,
    )


class RowSource(Protocol):
    """Rows of a feature matrix made on demand (lagged or band-passed features)."""

    @property
    def shape(self) -> tuple[int, int]: ...

    def rows(self, rows: slice) -> FloatArray: ...


def _mask_key(keep: NDArray[np.bool_]) -> bytes:
    return np.packbits(keep).tobytes()


def _rows(phi: FloatArray | RowSource, rows: slice) -> FloatArray:
    """Rows of a feature matrix (a view) or of a row source (made)."""
    return phi[rows] if isinstance(phi, np.ndarray) else phi.rows(rows)


@dataclass(frozen=True)
class FoldFit:
    """The cross-validation of one target over one feature set along the ridge path.

    ``scores[f, j]``: Pearson of held-out fold ``f`` (mean over its rides) at ``lambdas[j]``;
    ``best``: the index of the highest mean; ``weights``/``scales``/``offsets``: each fold's
    solution at the best λ (coefficients of the standardised columns, the column standard
    deviations of its training rides, the training mean of the input).
    """

    lambdas: tuple[float, ...]
    scores: FloatArray
    best: int
    weights: tuple[FloatArray, ...]
    scales: tuple[FloatArray, ...]
    offsets: tuple[float, ...]

    @property
    def score(self) -> float:
        """Mean held-out Pearson at the best λ (over the folds that score; NaN: none does)."""
        return float(_fold_mean(self.scores[:, self.best : self.best + 1])[0])

    @property
    def at_edge(self) -> bool:
        """The best λ is an end of the path (the path should be longer)."""
        return self.best in (0, len(self.lambdas) - 1)


def _fold_mean(scores: FloatArray) -> FloatArray:
    """Mean over the folds (rows) that score, per column; NaN where none does."""
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.asarray(np.nanmean(scores, axis=0))


def column_scale(stats: Sequence[RideStats], columns: NDArray[np.intp]) -> FloatArray:
    """Standard deviation of every feature column over the rides (1 where it is constant)."""
    n = sum(s.n for s in stats)
    s1 = sum(s.s1[columns] for s in stats) / n
    s2 = sum(s.s2[columns] for s in stats) / n
    scale = np.sqrt(np.maximum(s2 - s1 * s1, 0.0))
    scale[scale == 0] = 1.0
    return np.asarray(scale, dtype=np.float64)


def _pearson_from_stats(
    w: FloatArray,
    kgram: FloatArray,
    ks1: FloatArray,
    kcross: FloatArray,
    n: int,
    u1: float,
    u2: float,
) -> FloatArray:
    """Pearson of ``Φw`` (every column of ``w``) with ``u`` over the kept rows, from sums;
    NaN where the ride has fewer than two kept rows (it scores nothing)."""
    if n < 2:
        return np.full(w.shape[1], np.nan)
    sp = ks1 @ w
    spp = np.einsum("pj,pj->j", w, kgram @ w)
    spu = kcross @ w
    cov = spu - sp * u1 / n
    var_p = np.maximum(spp - sp * sp / n, 0.0)
    var_u = max(u2 - u1 * u1 / n, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        r = cov / np.sqrt(var_p * var_u)
    return np.where(np.isfinite(r), r, -1.0)


def ridge_cv(
    stats: Sequence[RideStats],
    folds: Sequence[Sequence[int]],
    targets: Sequence[str],
    *,
    columns: NDArray[np.intp] | None = None,
    lambdas: Sequence[float] = RIDGE_PATH,
) -> dict[str, FoldFit]:
    """Cross-validate every target along the ridge path, one eigendecomposition per fold.

    Each fold standardises the columns by its training rides (as a fit on those rides alone
    would) and solves ``(ΦᵀΦ + λN·I)θ = Φᵀ(u − ū)`` in the standardised space.

    Parameters
    ----------
    stats
        Per ride, from :func:`ride_stats` (all rides share one feature layout).
    folds
        Held-out ride indices per fold (:func:`ride_folds`).
    columns
        The feature subset to use (default all): a smaller candidate of the same method.
    """
    p = stats[0].gram.shape[0]
    cols = np.arange(p) if columns is None else np.asarray(columns)
    every = np.array_equal(cols, np.arange(p))  # the whole layout: no copies of its blocks
    ix = np.ix_(cols, cols)
    lam = np.asarray(lambdas, dtype=np.float64)

    def block(m: FloatArray) -> FloatArray:
        return m if every else m[ix]

    def part(v: FloatArray) -> FloatArray:
        return v if every else v[cols]

    # a ride's scoring Gram is one array for the targets whose kept rows agree: cut it once
    kgrams: dict[int, FloatArray] = {}

    def kblock(m: FloatArray) -> FloatArray:
        if id(m) not in kgrams:
            kgrams[id(m)] = block(m)
        return kgrams[id(m)]

    total_gram = sum(block(s.gram) for s in stats)
    total_rhs = {t: sum(part(s.rhs[t]) for s in stats) for t in targets}
    total_n = sum(s.n for s in stats)
    total_u = {t: sum(s.usum[t] for s in stats) for t in targets}
    scores = {t: np.zeros((len(folds), lam.size)) for t in targets}
    picks: dict[str, list[tuple[FloatArray, FloatArray, float]]] = {t: [] for t in targets}
    for f, held in enumerate(folds):
        train = [s for i, s in enumerate(stats) if i not in held]
        d = column_scale(train, cols)
        g = total_gram - sum(block(stats[r].gram) for r in held)
        n_train = total_n - sum(stats[r].n for r in held)
        # LAPACK's MRRR driver: the fastest of scipy's for a full dense decomposition here
        evals, vecs = linalg.eigh(g / np.outer(d, d), driver="evr", check_finite=False)
        evals = np.maximum(evals, 0.0)
        for t in targets:
            b = (total_rhs[t] - sum(part(stats[r].rhs[t]) for r in held)) / d
            beta = vecs.T @ b
            theta = vecs @ (beta[:, None] / (evals[:, None] + lam[None, :] * n_train))  # (p, L)
            w = theta / d[:, None]  # raw-feature weights
            per_ride = [
                _pearson_from_stats(
                    w,
                    kblock(stats[r].kgram[t]),
                    part(stats[r].ks1[t]),
                    part(stats[r].kcross[t]),
                    stats[r].kn[t],
                    stats[r].ku1[t],
                    stats[r].ku2[t],
                )
                for r in held
            ]
            with np.errstate(all="ignore"), warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN: the fold scores nothing
                scores[t][f] = np.nanmean(per_ride, axis=0)
            offset = (total_u[t] - sum(stats[r].usum[t] for r in held)) / n_train
            picks[t].append((theta, d, float(offset)))
    out = {}
    for t in targets:
        best = int(np.argmax(np.nan_to_num(_fold_mean(scores[t]), nan=-np.inf)))
        out[t] = FoldFit(
            tuple(float(x) for x in lam),
            scores[t],
            best,
            tuple(theta[:, best].copy() for theta, _, _ in picks[t]),
            tuple(d for _, d, _ in picks[t]),
            tuple(o for _, _, o in picks[t]),
        )
    return out

"""Prediction-error method for the general polynomial structure, and its named special cases.

Model (MATLAB ``idpoly``): ``A·y = Σᵢ Bᵢ/Fᵢ·uᵢ + C/D·e``. The one-step prediction error is

    e(t) = D/C·(A·y − Σᵢ Bᵢ/Fᵢ·uᵢ)

and ``θ = argmin V(θ) = e'e/N`` is found by Levenberg–Marquardt on the Gauss–Newton Hessian
``JᵀJ``. The gradients are filtered signals (Ljung §10.3), each computed once per iteration with
:func:`scipy.signal.lfilter` and then shifted for every lag:

* ∂e/∂aₖ   = (D/C·y)(t − k)
* ∂e/∂bᵢₖ  = −(D/(C·Fᵢ)·uᵢ)(t − nkᵢ − k)
* ∂e/∂cₖ   = −(e/C)(t − k)
* ∂e/∂dₖ   = (v/C)(t − k),   v = A·y − Σ Bᵢ/Fᵢ·uᵢ
* ∂e/∂fᵢₖ  = (D/(C·Fᵢ)·wᵢ)(t − k),   wᵢ = Bᵢ/Fᵢ·uᵢ

After each step the roots of F, C and D are reflected into the unit circle (projection), so the
predictor stays stable. ``focus="simulation"`` first fits ``A, B, F`` to the simulation error
``y − Σ Bᵢ/(A·Fᵢ)·uᵢ`` and then ``C, D`` to the remaining error with the dynamics fixed.
Filters start at rest (``initial="zero"``), or from the least-squares initial state
(``initial="estimate"``, :mod:`axlebox.process.sysid.initial`); all ``N`` samples enter the loss.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray
from scipy.signal import lfilter

from axlebox.errors import InputError, OrderError
from axlebox.process.arrays import as_inputs, as_output, check_order, per_input
from axlebox.process.sysid._lagged import check_excitation, shifted
from axlebox.process.sysid.arx import regressors, solve_qr, start_index
from axlebox.process.sysid.criteria import fit_percent
from axlebox.process.sysid.initial import INITIAL, FreeResponse, free_basis
from axlebox.process.sysid.iv import iv4
from axlebox.process.sysid.polymodel import PolyModel, bfilter
from axlebox.process.sysid.report import make_report, safe_fit
from axlebox.process.sysid.stability import stabilize

__all__ = ["ESTIMATORS", "ararx", "armax", "bj", "oe", "pem"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Structure:
    """Orders of the general model; parameter vector laid out as a, b…, c, d, f… (MATLAB)."""

    na: int
    nb: tuple[int, ...]
    nc: int
    nd: int
    nf: tuple[int, ...]
    nk: tuple[int, ...]

    @property
    def n_inputs(self) -> int:
        return len(self.nb)

    @property
    def n_params(self) -> int:
        return self.na + sum(self.nb) + self.nc + self.nd + sum(self.nf)

    def slices(self) -> dict[str, slice | list[slice]]:
        pos = 0

        def take(n: int) -> slice:
            nonlocal pos
            s = slice(pos, pos + n)
            pos += n
            return s

        a = take(self.na)
        b = [take(n) for n in self.nb]
        c = take(self.nc)
        d = take(self.nd)
        f = [take(n) for n in self.nf]
        return {"a": a, "b": b, "c": c, "d": d, "f": f}


@dataclass(frozen=True)
class _Polys:
    A: FloatArray
    B: list[FloatArray]
    C: FloatArray
    D: FloatArray
    F: list[FloatArray]


def _unpack(theta: FloatArray, s: Structure) -> _Polys:
    sl = s.slices()
    one = np.ones(1)
    a = np.concatenate([one, theta[sl["a"]]])  # type: ignore[index]
    b = [
        np.concatenate([np.zeros(k), theta[x]])
        for x, k in zip(sl["b"], s.nk, strict=True)  # type: ignore[arg-type]
    ]
    c = np.concatenate([one, theta[sl["c"]]])  # type: ignore[index]
    d = np.concatenate([one, theta[sl["d"]]])  # type: ignore[index]
    f = [np.concatenate([one, theta[x]]) for x in sl["f"]]  # type: ignore[union-attr]
    return _Polys(a, b, c, d, f)


def _pack(p: _Polys, s: Structure) -> FloatArray:
    parts = [p.A[1:]]
    parts += [b[k:] for b, k in zip(p.B, s.nk, strict=True)]
    parts += [p.C[1:], p.D[1:]]
    parts += [f[1:] for f in p.F]
    return np.concatenate(parts)


def _project(theta: FloatArray, s: Structure) -> FloatArray:
    """Reflect unstable roots of C, D and every F into the unit circle."""
    p = _unpack(theta, s)
    c, d = stabilize(p.C), stabilize(p.D)
    f = [stabilize(x) for x in p.F]
    if c is p.C and d is p.D and all(a is b for a, b in zip(f, p.F, strict=True)):
        return theta
    return _pack(_Polys(p.A, p.B, c, d, f), s)


# ---------------------------------------------------------------------- error + Jacobian
def _pred_error(
    theta: FloatArray, y: FloatArray, u: FloatArray, s: Structure, jac: bool
) -> tuple[FloatArray, FloatArray | None]:
    p = _unpack(theta, s)
    n = y.size
    w = [bfilter(b, f, u[:, i]) for i, (b, f) in enumerate(zip(p.B, p.F, strict=True))]
    v = lfilter(p.A, [1.0], y) if s.na else y.copy()
    for wi in w:
        v -= wi
    e = lfilter(p.D, p.C, v) if (s.nc or s.nd) else v
    if not jac:
        return e, None
    sl = s.slices()
    J = np.empty((n, s.n_params))
    if s.na:
        yf = lfilter(p.D, p.C, y) if (s.nc or s.nd) else y
        shifted(yf, range(1, s.na + 1), J, sl["a"].start)  # type: ignore[union-attr]
    for i in range(s.n_inputs):
        cf = np.convolve(p.C, p.F[i])
        bsl = sl["b"][i]  # type: ignore[index]
        if s.nb[i]:
            uf = lfilter(p.D, cf, u[:, i])
            shifted(uf, range(s.nk[i], s.nk[i] + s.nb[i]), J, bsl.start)
            J[:, bsl] *= -1.0
        if s.nf[i]:
            wf = lfilter(p.D, cf, w[i])
            shifted(wf, range(1, s.nf[i] + 1), J, sl["f"][i].start)  # type: ignore[index]
    if s.nc:
        ef = lfilter([1.0], p.C, e)
        shifted(ef, range(1, s.nc + 1), J, sl["c"].start)  # type: ignore[union-attr]
        J[:, sl["c"]] *= -1.0  # type: ignore[index]
    if s.nd:
        vf = lfilter([1.0], p.C, v)
        shifted(vf, range(1, s.nd + 1), J, sl["d"].start)  # type: ignore[union-attr]
    return e, J


def _sim_error(
    theta: FloatArray, y: FloatArray, u: FloatArray, s: Structure, jac: bool
) -> tuple[FloatArray, FloatArray | None]:
    """Simulation error ``y − Σ Bᵢ/(A·Fᵢ)·uᵢ`` and its Jacobian (C, D columns zero)."""
    p = _unpack(theta, s)
    n = y.size
    g = [
        bfilter(b, np.convolve(p.A, f), u[:, i])
        for i, (b, f) in enumerate(zip(p.B, p.F, strict=True))
    ]
    e = y - np.sum(g, axis=0)
    if not jac:
        return e, None
    sl = s.slices()
    J = np.zeros((n, s.n_params))
    if s.na:
        gf = lfilter([1.0], p.A, np.sum(g, axis=0))
        shifted(gf, range(1, s.na + 1), J, sl["a"].start)  # type: ignore[union-attr]
    for i in range(s.n_inputs):
        af = np.convolve(p.A, p.F[i])
        bsl = sl["b"][i]  # type: ignore[index]
        if s.nb[i]:
            uf = lfilter([1.0], af, u[:, i])
            shifted(uf, range(s.nk[i], s.nk[i] + s.nb[i]), J, bsl.start)
            J[:, bsl] *= -1.0
        if s.nf[i]:
            gfi = lfilter([1.0], p.F[i], g[i])
            shifted(gfi, range(1, s.nf[i] + 1), J, sl["f"][i].start)  # type: ignore[index]
    return e, J


ErrorFn = Callable[
    [FloatArray, FloatArray, FloatArray, Structure, bool], tuple[FloatArray, FloatArray | None]
]


@dataclass(frozen=True)
class _Result:
    theta: FloatArray
    loss: float
    iterations: int
    termination: str


def _lm(
    fn: ErrorFn,
    theta0: FloatArray,
    y: FloatArray,
    u: FloatArray,
    s: Structure,
    free: NDArray[np.bool_],
    *,
    maxiter: int,
    tol: float,
) -> _Result:
    """Levenberg–Marquardt with Marquardt scaling and stability projection after each step."""
    n = y.size
    theta = _project(theta0.copy(), s)
    e, J = fn(theta, y, u, s, True)
    loss = float(e @ e) / n
    if not np.isfinite(loss):
        raise OrderError("initial model gives a non-finite prediction error; check the data")
    lam = 1e-4
    termination = "max iterations"
    it = 0
    idx = np.flatnonzero(free)
    if idx.size == 0:
        return _Result(theta, loss, 0, "nothing to estimate")
    for it in range(1, maxiter + 1):  # noqa: B007 - the count is reported
        assert J is not None
        Jf = J[:, idx]
        g = Jf.T @ e
        H = Jf.T @ Jf
        hd = np.diag(H).copy()
        hd[hd <= 0] = 1.0
        scale = np.sqrt(hd)
        Hs = H / np.outer(scale, scale)
        gs = g / scale
        accepted = False
        for _ in range(12):
            M = Hs + lam * np.eye(idx.size)
            try:
                step_s = -scipy.linalg.solve(M, gs, assume_a="pos", check_finite=False)
            except (np.linalg.LinAlgError, ValueError):
                lam *= 10.0
                continue
            step = step_s / scale
            cand = theta.copy()
            cand[idx] += step
            cand = _project(cand, s)
            with np.errstate(over="ignore", invalid="ignore"):
                e_c, _ = fn(cand, y, u, s, False)
                loss_c = float(e_c @ e_c) / n
            if np.isfinite(loss_c) and loss_c < loss:
                accepted = True
                break
            lam *= 10.0
        if not accepted:
            termination = "no improvement"
            break
        rel = (loss - loss_c) / max(loss, np.finfo(float).tiny)
        small = np.linalg.norm(cand - theta) <= tol * (np.linalg.norm(theta) + tol)
        theta, loss = cand, loss_c
        lam = max(lam / 10.0, 1e-10)
        if rel < tol:
            termination = "tolerance"
            break
        if small:
            termination = "small step"
            break
        e, J = fn(theta, y, u, s, True)
    return _Result(theta, loss, it, termination)


# ---------------------------------------------------------------------- initialisation
def _ls_ar_ma(v: FloatArray, nd: int, nc: int) -> tuple[FloatArray, FloatArray]:
    """Hannan–Rissanen ARMA(nd, nc) of ``v``: ``D·v = C·e``; returns stable ``(C, D)``."""
    n = v.size
    e_hat = v
    if nc:
        nh = min(max(20, 3 * (nc + nd)), max(1, n // 10))
        start = nh
        ar = regressors(v, np.zeros((n, 0)), nh, (), (), start)
        try:
            th, _ = solve_qr(ar.phi, ar.target, "noise-model initialisation")
            e_hat = np.zeros(n)
            e_hat[start:] = ar.target - ar.phi @ th
        except OrderError:
            e_hat = v
    start = max(nd, nc) + (min(max(20, 3 * (nc + nd)), max(1, n // 10)) if nc else 0)
    if n - start <= nd + nc:
        return np.ones(nc + 1), np.ones(nd + 1)
    cols = []
    if nd:
        cols.append(-regressors(v, np.zeros((n, 0)), nd, (), (), start).phi)
    if nc:
        cols.append(regressors(e_hat, np.zeros((n, 0)), nc, (), (), start).phi)
    phi = np.hstack(cols)
    try:
        th, _ = solve_qr(phi, v[start:], "noise-model initialisation")
    except OrderError:
        th = np.zeros(nd + nc)
    d = stabilize(np.concatenate([[1.0], th[:nd]]))
    c = stabilize(np.concatenate([[1.0], th[nd:]]))
    return c, d


def _init_dynamics(y: FloatArray, u: FloatArray, s: Structure) -> _Polys:
    """A, B, F from ARX (nf = 0), iv4 (na = 0) or ARX with F = 1 (both)."""
    nu = s.n_inputs
    one = np.ones(1)
    a = one
    b = [np.zeros(k + nb) for k, nb in zip(s.nk, s.nb, strict=True)]
    f = [np.concatenate([one, np.zeros(nf)]) for nf in s.nf]
    if s.na or not any(s.nf):
        if s.na + sum(s.nb):
            start = start_index(s.na, s.nb, s.nk)
            reg = regressors(y, u, s.na, s.nb, s.nk, start)
            th, _ = solve_qr(reg.phi, reg.target, "initial ARX")
            a = stabilize(np.concatenate([one, th[: s.na]]))
            pos = s.na
            for i in range(nu):
                b[i] = np.concatenate([np.zeros(s.nk[i]), th[pos : pos + s.nb[i]]])
                pos += s.nb[i]
        return _Polys(a, b, one, one, f)
    for i in range(nu):
        if s.nb[i] == 0:
            continue
        ui = u[:, i]
        m = iv4(y, ui, s.nf[i], s.nb[i], s.nk[i]) if s.nf[i] else None
        if m is not None:
            f[i] = stabilize(m.A)
            b[i] = np.asarray(m.B, dtype=float).copy()
        else:
            start = start_index(0, (s.nb[i],), (s.nk[i],))
            reg = regressors(y, ui[:, None], 0, (s.nb[i],), (s.nk[i],), start)
            th, _ = solve_qr(reg.phi, reg.target, "initial FIR")
            b[i] = np.concatenate([np.zeros(s.nk[i]), th])
    return _Polys(a, b, one, one, f)


def _init_armax(y: FloatArray, u: FloatArray, s: Structure) -> _Polys:
    """Hannan–Rissanen for ARMAX: high-order ARX residual as the C regressors."""
    n = y.size
    nh = min(max(20, 3 * (s.na + s.nc)), max(1, n // 10))
    nbh = tuple(max(b, nh) if b else 0 for b in s.nb)
    start_h = start_index(nh, nbh, s.nk)
    reg_h = regressors(y, u, nh, nbh, s.nk, start_h)
    try:
        th, _ = solve_qr(reg_h.phi, reg_h.target, "ARMAX initialisation")
        e_hat = np.zeros(n)
        e_hat[start_h:] = reg_h.target - reg_h.phi @ th
    except OrderError:
        return _init_dynamics(y, u, s)
    start = max(start_h, start_index(s.na, s.nb, s.nk), s.nc)
    reg = regressors(y, u, s.na, s.nb, s.nk, start)
    phi = np.hstack([reg.phi, regressors(e_hat, np.zeros((n, 0)), s.nc, (), (), start).phi])
    th, _ = solve_qr(phi, reg.target, "ARMAX initialisation")
    one = np.ones(1)
    a = np.concatenate([one, th[: s.na]])
    b = []
    pos = s.na
    for i in range(s.n_inputs):
        b.append(np.concatenate([np.zeros(s.nk[i]), th[pos : pos + s.nb[i]]]))
        pos += s.nb[i]
    c = stabilize(np.concatenate([one, th[pos : pos + s.nc]]))
    f = [np.concatenate([one, np.zeros(nf)]) for nf in s.nf]
    return _Polys(a, b, c, one, f)


def _pick_roots(roots: NDArray[Any], near: NDArray[Any], k: int) -> NDArray[np.bool_]:
    """Mask of ``k`` roots (conjugate pairs kept together) closest to the roots ``near``."""
    mask = np.zeros(roots.size, dtype=bool)
    if k == 0 or roots.size == 0:
        return mask
    dist = np.min(np.abs(roots[:, None] - near[None, :]), axis=1) if near.size else np.abs(roots)
    for i in np.argsort(dist):
        if mask.sum() >= k:
            break
        if mask[i]:
            continue
        if abs(roots[i].imag) > 1e-12:
            j = int(np.argmin(np.abs(roots - np.conj(roots[i])) + np.where(mask, np.inf, 0.0)))
            if j != i and mask.sum() + 2 <= k:
                mask[i] = mask[j] = True
            continue
        mask[i] = True
    return mask


def _init_shared_a(y: FloatArray, u: FloatArray, s: Structure) -> _Polys | None:
    """Both A and F (SISO): split the iv4 denominator of order na+nf between A and F.

    A is shared by the dynamics ``B/(A·F)`` and the noise ``C/(A·D)``, so its roots are those of
    the dynamics denominator closest to the roots of an AR(na+nd) noise model of the residual.
    """
    if s.n_inputs != 1 or not s.nb[0]:
        return None
    n_den = s.na + s.nf[0]
    try:
        m = iv4(y, u[:, 0], n_den, s.nb[0], s.nk[0])
    except OrderError:
        return None
    rg = np.roots(stabilize(m.A))
    v = y - m.simulate(u[:, 0])
    c, dh = _ls_ar_ma(v, s.na + s.nd, s.nc)
    rh = np.roots(dh) if dh.size > 1 else np.zeros(0, dtype=complex)
    in_a = _pick_roots(rg, rh, s.na)
    if in_a.sum() != s.na:
        return None
    a = np.real(np.poly(rg[in_a])) if s.na else np.ones(1)
    f = np.real(np.poly(rg[~in_a])) if s.nf[0] else np.ones(1)
    in_ad = _pick_roots(rh, rg[in_a], s.na) if rh.size else np.zeros(0, dtype=bool)
    d = np.real(np.poly(rh[~in_ad])) if s.nd and rh.size - in_ad.sum() == s.nd else None
    if d is None:
        d = np.concatenate([[1.0], np.zeros(s.nd)])
    b = np.asarray(m.B, dtype=float).copy()
    return _Polys(a, [b], c, stabilize(d), [stabilize(f)])


#: Samples used to compute the starting point (the iteration itself uses all of them).
INIT_MAX_SAMPLES = 20_000


def _initial(y: FloatArray, u: FloatArray, s: Structure) -> FloatArray:
    y, u = y[:INIT_MAX_SAMPLES], u[:INIT_MAX_SAMPLES]
    if s.na and any(s.nf):
        shared = _init_shared_a(y, u, s)
        if shared is not None:
            return _pack(shared, s)
    if s.nc and s.na and not any(s.nf):
        p = _init_armax(y, u, s)
        c = p.C
        d = np.ones(1)
        if s.nd:
            v = _noise_residual(p, y, u)
            _, d = _ls_ar_ma(lfilter([1.0], c, v), s.nd, 0)
        return _pack(_Polys(p.A, p.B, c, d, p.F), s)
    p = _init_dynamics(y, u, s)
    c, d = np.ones(1), np.ones(1)
    if s.nc or s.nd:
        v = _noise_residual(p, y, u)
        c, d = _ls_ar_ma(v, s.nd, s.nc)
    return _pack(_Polys(p.A, p.B, c, d, p.F), s)


def _noise_residual(p: _Polys, y: FloatArray, u: FloatArray) -> FloatArray:
    v = lfilter(p.A, [1.0], y)
    for i, (b, f) in enumerate(zip(p.B, p.F, strict=True)):
        v -= bfilter(b, f, u[:, i])
    return v


# ---------------------------------------------------------------------- public
def _structure(
    u: FloatArray, na: int, nb: object, nc: int, nd: int, nf: object, nk: object
) -> Structure:
    nu = u.shape[1]
    return Structure(
        na=check_order(na, "na"),
        nb=per_input(nb, nu, "nb"),
        nc=check_order(nc, "nc"),
        nd=check_order(nd, "nd"),
        nf=per_input(nf, nu, "nf"),
        nk=per_input(nk, nu, "nk"),
    )


_FOCUS = ("prediction", "simulation")


def _pred_basis(theta: FloatArray, s: Structure, n: int) -> FreeResponse:
    """Free-response span of the prediction error ``D/C·(A·y − Σ Bᵢ/Fᵢ·uᵢ)``."""
    p = _unpack(theta, s)
    specs = [(p.D, p.C, s.na)]
    for b, f in zip(p.B, p.F, strict=True):
        specs.append((p.D, np.convolve(p.C, f), max(b.size, f.size) - 1))
    specs.append((np.ones(1), p.C, max(s.nc, s.nd)))
    return FreeResponse(free_basis(specs, n))


def _sim_basis(theta: FloatArray, s: Structure, n: int) -> FreeResponse:
    """Free-response span of the simulation error ``y − Σ Bᵢ/(A·Fᵢ)·uᵢ``."""
    p = _unpack(theta, s)
    specs = []
    for b, f in zip(p.B, p.F, strict=True):
        af = np.convolve(p.A, f)
        specs.append((np.ones(1), af, max(b.size, af.size) - 1))
    return FreeResponse(free_basis(specs, n))


def _estimating(
    fn: ErrorFn, basis: Callable[[FloatArray, Structure, int], FreeResponse]
) -> ErrorFn:
    """``fn`` with the least-squares initial state projected out (variable projection)."""

    def wrapped(
        theta: FloatArray, y: FloatArray, u: FloatArray, s: Structure, jac: bool
    ) -> tuple[FloatArray, FloatArray | None]:
        e, J = fn(theta, y, u, s, jac)
        fr = basis(theta, s, y.size)
        return fr.remove(e), (None if J is None else fr.remove(J))

    return wrapped


def _fit(
    method: str,
    y: ArrayLike,
    u: ArrayLike,
    orders: tuple[int, object, int, int, object, object],
    *,
    Ts: float,
    focus: str,
    initial: str,
    maxiter: int,
    tol: float,
    init: PolyModel | None,
    input_names: Sequence[str] | None,
    output_name: str | None,
) -> PolyModel:
    if focus not in _FOCUS:
        raise InputError(f"focus must be one of {list(_FOCUS)}, got {focus!r}")
    if initial not in INITIAL:
        raise InputError(f"initial must be one of {list(INITIAL)}, got {initial!r}")
    if isinstance(maxiter, bool) or not isinstance(maxiter, int) or maxiter < 0:
        raise InputError(f"maxiter must be an integer >= 0, got {maxiter!r}")
    if not (tol > 0):
        raise InputError(f"tol must be positive, got {tol!r}")
    yy = as_output(y)
    uu = as_inputs(u, yy.size)
    s = _structure(uu, *orders)
    check_excitation(uu, s.nb)
    d = s.n_params
    if d == 0:
        raise OrderError(f"{method} needs at least one parameter, all orders are zero")
    min_n = max(3 * d, d + 10) + max([0, *(k + b for k, b in zip(s.nk, s.nb, strict=True))])
    if yy.size < min_n:
        raise OrderError(
            f"{method} with {d} parameters needs at least {min_n} samples, got {yy.size}"
        )
    if init is not None:
        if init.n_inputs != s.n_inputs:
            raise InputError(
                f"init has {init.n_inputs} input(s) but u has {s.n_inputs}; they must match"
            )
        theta0 = _theta_from_model(init, s)
    else:
        theta0 = _initial(yy, uu, s)
    free_all = np.ones(d, dtype=bool)
    pred_fn: ErrorFn = _pred_error
    sim_fn: ErrorFn = _sim_error
    if initial == "estimate":
        pred_fn = _estimating(_pred_error, _pred_basis)
        sim_fn = _estimating(_sim_error, _sim_basis)
    if focus == "simulation" and (s.nc or s.nd):
        sl = s.slices()
        dyn = np.ones(d, dtype=bool)
        dyn[sl["c"]] = False  # type: ignore[index]
        dyn[sl["d"]] = False  # type: ignore[index]
        r1 = _lm(sim_fn, theta0, yy, uu, s, dyn, maxiter=maxiter, tol=tol)
        r2 = _lm(pred_fn, r1.theta, yy, uu, s, ~dyn, maxiter=maxiter, tol=tol)
        res = _Result(r2.theta, r2.loss, r1.iterations + r2.iterations, r1.termination)
    elif focus == "simulation":
        res = _lm(sim_fn, theta0, yy, uu, s, free_all, maxiter=maxiter, tol=tol)
    else:
        res = _lm(pred_fn, theta0, yy, uu, s, free_all, maxiter=maxiter, tol=tol)
    e, J = pred_fn(res.theta, yy, uu, s, True)
    n = yy.size
    loss = float(e @ e) / n
    assert J is not None
    cov = loss * np.linalg.pinv(J.T @ J)
    p = _unpack(res.theta, s)
    model = PolyModel(
        A=p.A,
        B=p.B,
        C=p.C,
        D=p.D,
        F=p.F,
        nk=s.nk,
        Ts=Ts,
        structure=method,
        input_names=None if input_names is None else tuple(input_names),
        output_name=output_name,
    )
    rep = make_report(
        method=method,
        loss=loss,
        n_samples=n,
        n_params=d,
        fit=safe_fit(yy, lambda: model.predict(yy, uu, None, initial=initial)),
        fit_prediction=fit_percent(yy, yy - e),
        iterations=res.iterations,
        termination=res.termination,
        focus=focus,
        initial=initial,
    )
    return model.replace(noise_variance=loss, covariance=cov, report=rep)


def _theta_from_model(m: PolyModel, s: Structure) -> FloatArray:
    have = Structure(
        na=m.A.size - 1, nb=m.nb, nc=m.C.size - 1, nd=m.D.size - 1, nf=m.nf, nk=m.delays
    )
    if have != s:
        raise OrderError(f"init model has orders {have}, expected {s}")
    return m.parameters()


def pem(
    y: ArrayLike,
    u: ArrayLike,
    na: int,
    nb: int | Sequence[int],
    nc: int,
    nd: int,
    nf: int | Sequence[int],
    nk: int | Sequence[int],
    *,
    Ts: float = 1.0,
    focus: str = "prediction",
    initial: str = "zero",
    maxiter: int = 100,
    tol: float = 1e-7,
    init: PolyModel | None = None,
    input_names: Sequence[str] | None = None,
    output_name: str | None = None,
) -> PolyModel:
    """General model ``A·y = Σ Bᵢ/Fᵢ·uᵢ(t−nkᵢ) + C/D·e`` by prediction-error minimisation.

    Minimises ``V(θ) = (1/N)·Σ e(t, θ)²`` with ``e = D/C·(A·y − Σ Bᵢ/Fᵢ·uᵢ)`` by
    Levenberg–Marquardt; F, C, D are kept stable by root reflection. Initialised from ARX,
    ``iv4`` and Hannan–Rissanen unless ``init`` is given.

    Parameters
    ----------
    y : array_like, shape (n_samples,)
    u : array_like, shape (n_samples,) or (n_samples, n_inputs)
    na, nc, nd : int
        Orders of A, C, D.
    nb, nf, nk : int or sequence of int
        Per input: number of B coefficients, order of F, delay.
    Ts : float, keyword-only
        Sample time in s.
    focus : {"prediction", "simulation"}
        Minimise the one-step prediction error, or fit the dynamics to the simulation error
        first and the noise model after.
    initial : {"zero", "estimate"}
        Filters start at rest, or from the least-squares initial state, re-estimated at every
        iteration by projecting the free-response span out of the error (variable projection;
        MATLAB ``InitialCondition="estimate"``). The report's fit uses the same choice.
    maxiter : int
        Maximum Levenberg–Marquardt iterations.
    tol : float
        Stop when the relative loss decrease or the relative step falls below ``tol``.
    init : PolyModel, optional
        Starting model with exactly these orders.
    input_names, output_name : optional
        Signal names kept in the model.

    Returns
    -------
    PolyModel
        With ``covariance = V·(JᵀJ)⁻¹`` and a :class:`FitReport`.
    """
    return _fit(
        "pem",
        y,
        u,
        (na, nb, nc, nd, nf, nk),
        Ts=Ts,
        focus=focus,
        initial=initial,
        maxiter=maxiter,
        tol=tol,
        init=init,
        input_names=input_names,
        output_name=output_name,
    )


def armax(
    y: ArrayLike,
    u: ArrayLike,
    na: int,
    nb: int | Sequence[int],
    nc: int,
    nk: int | Sequence[int],
    *,
    Ts: float = 1.0,
    focus: str = "prediction",
    initial: str = "zero",
    maxiter: int = 100,
    tol: float = 1e-7,
    init: PolyModel | None = None,
    input_names: Sequence[str] | None = None,
    output_name: str | None = None,
) -> PolyModel:
    """ARMAX ``A·y = B·u(t−nk) + C·e`` by PEM (see :func:`pem` for the options)."""
    return _fit(
        "armax",
        y,
        u,
        (na, nb, nc, 0, 0, nk),
        Ts=Ts,
        focus=focus,
        initial=initial,
        maxiter=maxiter,
        tol=tol,
        init=init,
        input_names=input_names,
        output_name=output_name,
    )


def oe(
    y: ArrayLike,
    u: ArrayLike,
    nb: int | Sequence[int],
    nf: int | Sequence[int],
    nk: int | Sequence[int],
    *,
    Ts: float = 1.0,
    focus: str = "prediction",
    initial: str = "zero",
    maxiter: int = 100,
    tol: float = 1e-7,
    init: PolyModel | None = None,
    input_names: Sequence[str] | None = None,
    output_name: str | None = None,
) -> PolyModel:
    """Output-error ``y = B/F·u(t−nk) + e`` by PEM (prediction = simulation error)."""
    return _fit(
        "oe",
        y,
        u,
        (0, nb, 0, 0, nf, nk),
        Ts=Ts,
        focus=focus,
        initial=initial,
        maxiter=maxiter,
        tol=tol,
        init=init,
        input_names=input_names,
        output_name=output_name,
    )


def bj(
    y: ArrayLike,
    u: ArrayLike,
    nb: int | Sequence[int],
    nc: int,
    nd: int,
    nf: int | Sequence[int],
    nk: int | Sequence[int],
    *,
    Ts: float = 1.0,
    focus: str = "prediction",
    initial: str = "zero",
    maxiter: int = 100,
    tol: float = 1e-7,
    init: PolyModel | None = None,
    input_names: Sequence[str] | None = None,
    output_name: str | None = None,
) -> PolyModel:
    """Box–Jenkins ``y = B/F·u(t−nk) + C/D·e`` by PEM (see :func:`pem`)."""
    return _fit(
        "bj",
        y,
        u,
        (0, nb, nc, nd, nf, nk),
        Ts=Ts,
        focus=focus,
        initial=initial,
        maxiter=maxiter,
        tol=tol,
        init=init,
        input_names=input_names,
        output_name=output_name,
    )


def ararx(
    y: ArrayLike,
    u: ArrayLike,
    na: int,
    nb: int | Sequence[int],
    nd: int,
    nk: int | Sequence[int],
    *,
    Ts: float = 1.0,
    focus: str = "prediction",
    initial: str = "zero",
    maxiter: int = 100,
    tol: float = 1e-7,
    init: PolyModel | None = None,
    input_names: Sequence[str] | None = None,
    output_name: str | None = None,
) -> PolyModel:
    """ARARX ``A·y = B·u(t−nk) + 1/D·e`` by PEM (see :func:`pem`)."""
    return _fit(
        "ararx",
        y,
        u,
        (na, nb, 0, nd, 0, nk),
        Ts=Ts,
        focus=focus,
        initial=initial,
        maxiter=maxiter,
        tol=tol,
        init=init,
        input_names=input_names,
        output_name=output_name,
    )


#: PEM-family estimators by structure name, each taking the orders in MATLAB's order.
ESTIMATORS: dict[str, Callable[..., PolyModel]] = {
    "armax": armax,
    "oe": oe,
    "bj": bj,
    "ararx": ararx,
    "pem": pem,
}

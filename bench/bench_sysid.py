"""System identification: axlebox against SIPPY (``sippy-unipi``), same data, same orders.

Run from the repository root::

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_sysid.py         # ~1-2 min
    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_sysid.py --full  # + SIPPY OE/BJ at
                                                                         # N = 100 000 (~10 min)

One BLAS thread: on a shared 2-core machine, threaded BLAS mostly spins and makes both
packages' timings erratic.

Times are the best of ``--repeat`` warm runs (each estimator is run once before timing).
Validation fit is the simulation (and one-step prediction) fit % on a fresh record of the same
system (MATLAB definition); ``V = a / b`` in the note is the estimation loss ``e'e/N`` (zero
initial state, the criterion PEM minimises) of axlebox's and SIPPY's model. SIPPY's delay
``theta`` is MATLAB's ``nk − 1``; the orders below are matched.
SIPPY is a bench-only dependency: ``.venv/bin/pip install sippy-unipi``.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import platform
import time
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.signal import lfilter

from axlebox.process import armax, arx, arx_search, bj, oe
from axlebox.process.sysid.criteria import fit_percent

try:  # bench-only peer
    from sippy_unipi import system_identification as sippy_id
except ImportError:  # pragma: no cover - reported in the table
    sippy_id = None


# ---------------------------------------------------------------------- data
@dataclass(frozen=True)
class Data:
    y: np.ndarray
    u: np.ndarray
    y_val: np.ndarray
    u_val: np.ndarray


def _second_order(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """y = q⁻¹(1 + 0.5q⁻¹)/(1 − 1.5q⁻¹ + 0.7q⁻²)·u + 0.3·(1 + 0.8q⁻¹)/(1 − 0.9q⁻¹)·e."""
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    e = rng.standard_normal(n)
    y = lfilter([0.0, 1.0, 0.5], [1.0, -1.5, 0.7], u) + 0.3 * lfilter([1, 0.8], [1, -0.9], e)
    return y, u


def second_order(n: int) -> Data:
    y, u = _second_order(n, 1)
    yv, uv = _second_order(n, 2)
    return Data(y, u, yv, uv)


def _armax_data(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A true ARMAX system: A·y = B·u + C·e with C = 1 + 0.5q⁻¹."""
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    e = 0.5 * rng.standard_normal(n)
    a = [1.0, -1.5, 0.7]
    return lfilter([0.0, 1.0, 0.5], a, u) + lfilter([1.0, 0.5], a, e), u


def armax_data(n: int) -> Data:
    y, u = _armax_data(n, 5)
    yv, uv = _armax_data(n, 6)
    return Data(y, u, yv, uv)


def _high_order(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """An 8th-order, lightly damped system (4 modes, Ts = 1/150 s) with ARMA(2,1) noise."""
    ts = 1.0 / 150.0
    poles = []
    for f_hz, zeta in ((4.0, 0.08), (11.0, 0.05), (27.0, 0.1), (48.0, 0.15)):
        wn = 2 * np.pi * f_hz
        s = -zeta * wn + 1j * wn * np.sqrt(1 - zeta**2)
        poles += [np.exp(s * ts), np.exp(np.conj(s) * ts)]
    a = np.real(np.poly(poles))
    b = np.real(np.poly([0.9, -0.5, 0.3 + 0.6j, 0.3 - 0.6j]))
    b = np.concatenate([[0.0], b / np.sum(b) * np.sum(a)])  # unit DC gain, nk = 1
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    e = rng.standard_normal(n)
    y = lfilter(b, a, u) + 0.05 * lfilter([1.0, 0.5], [1.0, -1.6, 0.8], e)
    return y, u


def high_order(n: int) -> Data:
    y, u = _high_order(n, 3)
    yv, uv = _high_order(n, 4)
    return Data(y, u, yv, uv)


# ---------------------------------------------------------------------- runners
def _best_time(fn: Callable[[], Any], repeat: int, warm: bool = True) -> tuple[float, Any]:
    if warm:
        fn()
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def _sippy_ba(model: Any) -> tuple[np.ndarray, np.ndarray]:
    g = model.G
    num = np.atleast_1d(np.squeeze(np.asarray(g.num[0][0], dtype=float)))
    den = np.atleast_1d(np.squeeze(np.asarray(g.den[0][0], dtype=float)))
    num = np.concatenate([np.zeros(den.size - num.size), num])  # same length: z ≡ q⁻¹ form
    return num / den[0], den / den[0]


def _sippy_h(model: Any) -> tuple[np.ndarray, np.ndarray]:
    h = model.H
    num = np.atleast_1d(np.squeeze(np.asarray(h.num[0][0], dtype=float)))
    den = np.atleast_1d(np.squeeze(np.asarray(h.den[0][0], dtype=float)))
    size = max(num.size, den.size)
    num = np.concatenate([np.zeros(size - num.size), num])
    den = np.concatenate([np.zeros(size - den.size), den])
    return num / den[0], den / den[0]


def _sippy_fits(model: Any, d: Data) -> tuple[float, float]:
    """SIPPY model's validation fits: simulation, and one-step ``ŷ = (1 − H⁻¹)y + H⁻¹G·u``."""
    bg, ag = _sippy_ba(model)
    bh, ah = _sippy_h(model)
    sim = lfilter(bg, ag, d.u_val)
    pred = (
        d.y_val
        - lfilter(ah, bh, d.y_val)
        + lfilter(np.convolve(ah, bg), np.convolve(bh, ag), d.u_val)
    )
    return fit_percent(d.y_val, sim), fit_percent(d.y_val, pred)


def _sippy_loss(model: Any, d: Data) -> float:
    """MATLAB's loss ``V = e'e/N`` of a SIPPY model on the estimation data (zero state)."""
    bg, ag = _sippy_ba(model)
    bh, ah = _sippy_h(model)
    e = lfilter(ah, bh, d.y - lfilter(bg, ag, d.u))
    return float(e @ e) / d.y.size


def _ax_loss(model: Any, d: Data) -> float:
    """The same loss for an axlebox model (all N samples, zero state)."""
    e = model.residuals(d.y, d.u)
    return float(e @ e) / d.y.size


def _ax_fits(model: Any, d: Data) -> tuple[float, float]:
    return (
        fit_percent(d.y_val, model.simulate(d.u_val)),
        fit_percent(d.y_val, model.predict(d.y_val, d.u_val, 1)),
    )


def _sippy(y: np.ndarray, u: np.ndarray, method: str, **kw: Any) -> Any:
    with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return sippy_id(y, u, method, **kw)


# (label, axlebox call, SIPPY method, SIPPY kwargs): SIPPY theta = nk − 1
CASES: list[tuple[str, Callable[[Data], Any], str, dict[str, Any]]] = [
    ("ARX(2,2,1)", lambda d: arx(d.y, d.u, 2, 2, 1), "ARX", {"ARX_orders": [2, 2, 0]}),
    (
        "ARMAX(2,2,1,1)",
        lambda d: armax(d.y, d.u, 2, 2, 1, 1),
        "ARMAX",
        {"ARMAX_orders": [2, 2, 1, 0]},
    ),
    ("OE(2,2,1)", lambda d: oe(d.y, d.u, 2, 2, 1), "OE", {"OE_orders": [2, 2, 0]}),
    (
        "BJ(2,1,1,2,1)",
        lambda d: bj(d.y, d.u, 2, 1, 1, 2, 1),
        "BJ",
        {"BJ_orders": [2, 1, 1, 2, 0]},
    ),
]


@dataclass
class Row:
    case: str
    n: int
    t_ax: float
    t_sippy: float | None
    fit_ax: float | None
    fit_sippy: float | None
    note: str = ""
    pred_ax: float | None = None
    pred_sippy: float | None = None

    def line(self) -> str:
        def f(x: float | None, fmt: str) -> str:
            return "—" if x is None else format(x, fmt)

        ratio = None if self.t_sippy is None else self.t_sippy / self.t_ax
        return (
            f"| {self.case} | {self.n} | {f(self.t_ax * 1e3, '.1f')} | "
            f"{f(None if self.t_sippy is None else self.t_sippy * 1e3, '.1f')} | "
            f"{f(ratio, '.0f')}{'×' if ratio is not None else ''} | {f(self.fit_ax, '.2f')} | "
            f"{f(self.fit_sippy, '.2f')} | {f(self.pred_ax, '.2f')} | {f(self.pred_sippy, '.2f')} "
            f"| {self.note} |"
        )


def bench_structures(d: Data, repeat: int, sippy_slow: bool) -> Iterator[Row]:
    n = d.y.size
    for label, ax_call, method, kw in CASES:
        t_ax, m = _best_time(lambda ax_call=ax_call: ax_call(d), repeat)
        fit_ax, pred_ax = _ax_fits(m, d)
        t_s = fit_s = pred_s = None
        note = ""
        if sippy_id is None:
            note = "SIPPY not installed"
        elif n > 20_000 and method in ("OE", "BJ") and not sippy_slow:
            note = "SIPPY skipped (minutes; --full)"
        else:
            reps = 1 if n > 20_000 else repeat
            t_s, ms = _best_time(
                lambda method=method, kw=kw: _sippy(d.y, d.u, method, **kw),
                reps,
                warm=n <= 20_000,
            )
            fit_s, pred_s = _sippy_fits(ms, d)
            note = f"V = {_ax_loss(m, d):.5f} / {_sippy_loss(ms, d):.5f}"
        yield Row(label, n, t_ax, t_s, fit_ax, fit_s, note, pred_ax, pred_s)


def bench_armax_true(repeat: int) -> list[Row]:
    """ARMAX where ARMAX is the true structure (the comparison above is mis-specified)."""
    d = armax_data(3000)
    t_ax, m = _best_time(lambda: armax(d.y, d.u, 2, 2, 1, 1), repeat)
    fit_ax, pred_ax = _ax_fits(m, d)
    t_s = fit_s = pred_s = None
    if sippy_id is not None:
        t_s, ms = _best_time(lambda: _sippy(d.y, d.u, "ARMAX", ARMAX_orders=[2, 2, 1, 0]), repeat)
        fit_s, pred_s = _sippy_fits(ms, d)
    note = "true structure"
    if sippy_id is not None:
        note += f"; V = {_ax_loss(m, d):.5f} / {_sippy_loss(ms, d):.5f}"
    return [
        Row("ARMAX(2,2,1,1), ARMAX data", 3000, t_ax, t_s, fit_ax, fit_s, note, pred_ax, pred_s)
    ]


def bench_targets(repeat: int) -> list[Row]:
    d = high_order(3000)
    rows = []
    t, m = _best_time(lambda: arx(d.y, d.u, 33, 29, 1), repeat)
    t_s = fit_s = None
    if sippy_id is not None:
        t_s, ms = _best_time(lambda: _sippy(d.y, d.u, "ARX", ARX_orders=[33, 29, 0]), repeat)
        b, a = _sippy_ba(ms)
        fit_s = fit_percent(d.y_val, lfilter(b, a, d.u_val))
    rows.append(
        Row(
            "ARX(33,29,1)",
            3000,
            t,
            t_s,
            fit_percent(d.y_val, m.simulate(d.u_val)),
            fit_s,
            "target < 20 ms",
        )
    )
    # AIC search over the same 400 structures (SIPPY theta 0..3 = nk 1..4)
    t, res = _best_time(
        lambda: arx_search(d.y, d.u, na=range(0, 10), nb=range(1, 11), nk=range(1, 5)), repeat
    )
    t_s = fit_s = None
    note = f"axlebox picks {tuple(res.best.orders.values())}"
    if sippy_id is not None:
        t_s, ms = _best_time(
            lambda: _sippy(d.y, d.u, "ARX", IC="AIC", na_ord=[0, 9], nb_ord=[1, 10], delays=[0, 3]),
            1,
            warm=False,
        )
        b, a = _sippy_ba(ms)
        fit_s = fit_percent(d.y_val, lfilter(b, a, d.u_val))
        note += f", SIPPY picks (na, nb, nk) = ({ms.na}, {ms.nb}, {ms.theta + 1})"
    rows.append(
        Row(
            "ARX AIC search, 400 structures",
            3000,
            t,
            t_s,
            fit_percent(d.y_val, res.model.simulate(d.u_val)),
            fit_s,
            note,
        )
    )
    t, res = _best_time(
        lambda: arx_search(d.y, d.u, na=range(0, 41), nb=range(0, 41), nk=range(0, 11)), repeat
    )
    rows.append(
        Row(
            f"ARX AIC search na,nb ≤ 40, nk ≤ 10 ({len(res.candidates)} structures)",
            3000,
            t,
            None,
            fit_percent(d.y_val, res.model.simulate(d.u_val)),
            None,
            f"target < 2 s; picks {tuple(res.best.orders.values())}",
        )
    )
    t, m = _best_time(lambda: bj(d.y, d.u, 25, 1, 17, 25, 1), 1)
    rows.append(
        Row(
            "BJ(25,1,17,25,1)",
            3000,
            t,
            None,
            fit_percent(d.y_val, m.simulate(d.u_val)),
            None,
            f"target < 5 s; {m.report.iterations} it., {m.report.termination}",
        )
    )
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--full", action="store_true", help="also SIPPY OE/BJ at N = 100 000")
    ap.add_argument("--sizes", type=int, nargs="+", default=[3000, 100_000])
    args = ap.parse_args()
    print(
        f"# {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; {' '.join(os.uname())}; "
        f"{_cpu()}; numpy {np.__version__}; SIPPY {_sippy_version()}"
    )
    print(
        "| case | N | axlebox ms | SIPPY ms | SIPPY/axlebox | axlebox val sim fit % | "
        "SIPPY val sim fit % | axlebox val 1-step fit % | SIPPY val 1-step fit % | note |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for n in args.sizes:
        for row in bench_structures(second_order(n), args.repeat if n <= 20_000 else 1, args.full):
            print(row.line(), flush=True)
    for row in bench_armax_true(args.repeat) + bench_targets(args.repeat):
        print(row.line(), flush=True)


def _cpu() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def _sippy_version() -> str:
    try:
        from importlib.metadata import version

        return version("sippy-unipi")
    except Exception:
        return "not installed"


if __name__ == "__main__":
    main()

"""The one polynomial model type, following MATLAB's ``idpoly``.

The model is

    A(q)·y(t) = Σᵢ Bᵢ(q)/Fᵢ(q)·uᵢ(t) + C(q)/D(q)·e(t)

with polynomials in the delay operator q⁻¹ stored as coefficient arrays
``[p0, p1, ..., pn]`` meaning ``p0 + p1·q⁻¹ + ... + pn·q⁻ⁿ``. A, C, D, F are monic
(``p0 = 1``); ``Bᵢ`` carries ``nkᵢ`` leading zeros (the input delay), so its length is
``nkᵢ + nbᵢ``. Orders are MATLAB's ``[na nb nc nd nf nk]``; ``Ts`` is the sample time in s.

For a single input ``B`` and ``F`` are 1-D arrays and ``nk`` an int. For several inputs (MISO)
``B`` and ``F`` are 2-D ``(n_inputs, L)`` arrays, one zero-padded row per input (trailing zeros
do not change a polynomial in q⁻¹), and ``nk`` is a tuple; the true per-input orders are kept in
:attr:`PolyModel.nb` and :attr:`PolyModel.nf`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.signal import lfilter

from axlebox.errors import ConfigError, InputError, OrderError
from axlebox.process.arrays import as_inputs, as_output
from axlebox.process.sysid.report import FitReport

__all__ = ["SCHEMA", "Dynamics", "FreqResponse", "PoleInfo", "PolyModel", "damp"]

FloatArray = NDArray[np.float64]

#: JSON schema tag written by :meth:`PolyModel.to_dict`.
SCHEMA = "axlebox.polymodel/1"


def _poly(p: ArrayLike | None, name: str, *, monic: bool) -> FloatArray:
    arr = np.array([1.0] if p is None else p, dtype=np.float64, copy=True).reshape(-1)
    if arr.size == 0:
        raise OrderError(f"polynomial {name} is empty; use [1] for 'absent'")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"polynomial {name} has non-finite coefficients: {arr!r}")
    if monic and arr[0] != 1.0:
        raise OrderError(f"polynomial {name} must be monic (leading coefficient 1), got {arr[0]!r}")
    arr.flags.writeable = False
    return arr


def _rows(p: ArrayLike | Sequence[ArrayLike], name: str) -> list[FloatArray]:
    """Split B or F into one 1-D float row per input (ragged lists allowed)."""
    if isinstance(p, list | tuple) and p and not np.isscalar(p[0]):
        rows = [np.array(r, dtype=np.float64).reshape(-1) for r in p]
    else:
        arr = np.array(p, dtype=np.float64)
        if arr.ndim <= 1:
            rows = [arr.reshape(-1)]
        elif arr.ndim == 2:
            rows = [r.copy() for r in arr]
        else:
            raise OrderError(f"{name} must be 1-D or (n_inputs, L), got shape {arr.shape}")
    for i, r in enumerate(rows):
        if r.size == 0 and name != "B":
            raise OrderError(f"{name}[{i}] is empty")
        if not np.all(np.isfinite(r)):
            raise InputError(f"{name}[{i}] has non-finite coefficients: {r!r}")
    return rows


def bfilter(b: FloatArray, a: FloatArray, x: FloatArray) -> FloatArray:
    """``lfilter(b, a, x)`` that accepts an empty or all-zero ``b`` (``nb = 0``)."""
    if b.size == 0 or not np.any(b):
        return np.zeros(x.shape[0])
    out: FloatArray = lfilter(b, a, x)
    return out


def _pad(rows: Sequence[FloatArray]) -> FloatArray:
    width = max(1, *(r.size for r in rows))
    out = np.zeros((len(rows), width))
    for i, r in enumerate(rows):
        out[i, : r.size] = r
    return out


def _roots(p: FloatArray) -> NDArray[np.complex128]:
    """Roots in z of a polynomial in q⁻¹ (leading zeros dropped, i.e. delays not counted)."""
    nz = np.flatnonzero(p)
    if nz.size == 0:
        return np.zeros(0, dtype=complex)
    trimmed = p[nz[0] : nz[-1] + 1]
    out: NDArray[np.complex128] = np.roots(trimmed).astype(np.complex128)
    return out


@dataclass(frozen=True)
class PoleInfo:
    """Poles with the natural frequency and damping ratio of each (MATLAB ``damp``).

    For a discrete pole ``p`` the equivalent continuous pole is ``s = log(p)/Ts``;
    ``wn = |s|`` in rad/s and ``zeta = −Re(s)/|s|``. A pole at the origin has ``wn = inf`` and
    ``zeta = 1``. Sorted by ``wn``.
    """

    poles: NDArray[np.complex128]
    wn: FloatArray
    zeta: FloatArray
    magnitude: FloatArray

    @property
    def frequency_hz(self) -> FloatArray:
        """Natural frequencies in Hz."""
        return self.wn / (2.0 * np.pi)


def damp(poles: ArrayLike, Ts: float) -> PoleInfo:
    """Natural frequency and damping of discrete-time poles.

    Parameters
    ----------
    poles : array_like of complex
        Poles in z.
    Ts : float
        Sample time in s.

    Returns
    -------
    PoleInfo
        ``wn = |log(p)|/Ts`` and ``zeta = −cos(∠log p)``, sorted by ``wn``.
    """
    p = np.asarray(poles, dtype=complex).reshape(-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.log(p) / Ts
        wn = np.abs(s)
        zeta = np.where(np.isfinite(wn) & (wn > 0), -s.real / wn, 1.0)
    zeta = np.where(p == 0, 1.0, zeta)
    wn = np.where(p == 0, np.inf, wn)
    order = np.lexsort((p.imag, wn))
    return PoleInfo(poles=p[order], wn=wn[order], zeta=zeta[order], magnitude=np.abs(p[order]))


@dataclass(frozen=True)
class FreqResponse:
    """Frequency response of a model: ``G`` per input and the noise model ``H``.

    Attributes
    ----------
    omega : ndarray, shape (n_freq,)
        Angular frequency in rad/s (``0 .. π/Ts``).
    G : ndarray of complex, shape (n_inputs, n_freq)
        ``Bᵢ/(A·Fᵢ)`` evaluated at ``z = exp(iωTs)``.
    H : ndarray of complex, shape (n_freq,)
        ``C/(A·D)`` at the same frequencies.
    """

    omega: FloatArray
    G: NDArray[np.complex128]
    H: NDArray[np.complex128]

    @property
    def frequency_hz(self) -> FloatArray:
        """Frequencies in Hz."""
        return self.omega / (2.0 * np.pi)


@dataclass(frozen=True)
class Dynamics:
    """The input-output part ``G = B/(A·F)`` of one input, unpadded, for inversion.

    ``y_G = lfilter(numerator, denominator, u)``; ``numerator`` carries the ``nk`` leading zeros
    (use :attr:`numerator_no_delay` and shift by ``nk`` for a delay-free inverse).
    """

    numerator: FloatArray
    denominator: FloatArray
    nk: int
    Ts: float

    @property
    def numerator_no_delay(self) -> FloatArray:
        """``B`` without its ``nk`` leading zeros."""
        return self.numerator[self.nk :]


def _polyval_zinv(p: FloatArray, zinv: NDArray[np.complex128]) -> NDArray[np.complex128]:
    out: NDArray[np.complex128] = np.asarray(
        np.polynomial.polynomial.polyval(zinv, p), dtype=np.complex128
    )
    return out


@dataclass(frozen=True, eq=False)
class PolyModel:
    """Polynomial input-output model ``A·y = Σ Bᵢ/Fᵢ·uᵢ + C/D·e`` (MATLAB ``idpoly``).

    Parameters
    ----------
    A, C, D : array_like
        Monic polynomials in q⁻¹ (``[1]`` when absent).
    B : array_like
        Input polynomial(s) with ``nk`` leading zeros: 1-D for one input; a 2-D array or a list of
        1-D arrays (one per input) for several.
    F : array_like, optional
        Monic input denominator(s), shaped like ``B``; default ``[1]`` for every input.
    nk : int or sequence of int, optional
        Input delay(s) in samples; default: the number of leading zeros of each ``B`` row.
    Ts : float
        Sample time in seconds.
    noise_variance : float
        Variance of ``e`` (the loss ``V`` of the estimator).
    covariance : ndarray, optional
        Covariance of the free parameters, ordered as :meth:`parameters`.
    report : FitReport, optional
        Estimation report.
    structure : str
        Structure name (``"arx"``, ``"armax"``, ``"oe"``, ``"bj"``, ``"ararx"``, ``"pem"``).
    input_names, output_name : optional
        Signal names (``<place>.<quantity>.<axis>``), kept in the model file.

    Examples
    --------
    >>> m = PolyModel(A=[1, -0.5], B=[0, 1.0], Ts=0.01)
    >>> m.nk, m.orders["na"], m.orders["nb"]
    (1, 1, 1)
    >>> m.simulate([1.0, 0.0, 0.0]).tolist()
    [0.0, 1.0, 0.5]
    """

    A: FloatArray
    B: Any  # 1-D ndarray (one input) or 2-D (n_inputs, L); a ragged list is accepted
    C: FloatArray = field(default_factory=lambda: np.ones(1))
    D: FloatArray = field(default_factory=lambda: np.ones(1))
    F: Any = None  # shaped like B
    nk: int | tuple[int, ...] | None = None
    Ts: float = 1.0
    noise_variance: float = float("nan")
    covariance: FloatArray | None = None
    report: FitReport | None = None
    structure: str = "pem"
    input_names: tuple[str, ...] | None = None
    output_name: str | None = None
    _b_rows: tuple[FloatArray, ...] = field(init=False, repr=False)
    _f_rows: tuple[FloatArray, ...] = field(init=False, repr=False)
    _nk: tuple[int, ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        put = object.__setattr__
        put(self, "A", _poly(self.A, "A", monic=True))
        put(self, "C", _poly(self.C, "C", monic=True))
        put(self, "D", _poly(self.D, "D", monic=True))
        b_rows = _rows(self.B, "B")
        nu = len(b_rows)
        if self.F is None:
            f_rows = [np.ones(1) for _ in range(nu)]
        else:
            f_rows = _rows(self.F, "F")
            if len(f_rows) != nu:
                raise OrderError(f"F has {len(f_rows)} row(s) but B has {nu}; give one per input")
        for i, r in enumerate(f_rows):
            if r[0] != 1.0:
                raise OrderError(f"F[{i}] must be monic (leading coefficient 1), got {r[0]!r}")
        if self.nk is None:
            nk = tuple(int(np.flatnonzero(r)[0]) if np.any(r) else int(r.size) for r in b_rows)
        else:
            raw: tuple[Any, ...] = (
                (self.nk,) if isinstance(self.nk, int | np.integer) else tuple(self.nk)
            )
            if len(raw) != nu:
                raise OrderError(f"nk must have one entry per input ({nu}), got {raw!r}")
            nk = tuple(int(k) for k in raw)
            for i, (k, r) in enumerate(zip(nk, b_rows, strict=True)):
                if k < 0 or k > r.size or np.any(r[:k] != 0.0):
                    raise OrderError(
                        f"B[{i}] must start with nk={k} zeros (MATLAB convention), got {r!r}"
                    )
        for r in (*b_rows, *f_rows):
            r.flags.writeable = False
        put(self, "_b_rows", tuple(b_rows))
        put(self, "_f_rows", tuple(f_rows))
        put(self, "_nk", nk)
        if nu == 1:
            put(self, "B", b_rows[0])
            put(self, "F", f_rows[0])
            put(self, "nk", nk[0])
        else:
            bp, fp = _pad(b_rows), _pad(f_rows)
            bp.flags.writeable = False
            fp.flags.writeable = False
            put(self, "B", bp)
            put(self, "F", fp)
            put(self, "nk", nk)
        if not (np.isfinite(self.Ts) and self.Ts > 0):
            raise InputError(f"Ts must be a positive number of seconds, got {self.Ts!r}")
        put(self, "Ts", float(self.Ts))
        if self.covariance is not None:
            cov = np.array(self.covariance, dtype=np.float64)
            d = self.n_params
            if cov.shape != (d, d):
                raise InputError(f"covariance must have shape ({d}, {d}), got {cov.shape}")
            cov.flags.writeable = False
            put(self, "covariance", cov)
        if self.input_names is not None:
            names = tuple(self.input_names)
            if len(names) != nu:
                raise InputError(f"input_names must have {nu} entries, got {names!r}")
            put(self, "input_names", names)

    # ------------------------------------------------------------------ structure
    @property
    def n_inputs(self) -> int:
        """Number of inputs."""
        return len(self._b_rows)

    @property
    def b_rows(self) -> tuple[FloatArray, ...]:
        """``Bᵢ`` per input, each with its ``nkᵢ`` leading zeros (unpadded)."""
        return self._b_rows

    @property
    def f_rows(self) -> tuple[FloatArray, ...]:
        """``Fᵢ`` per input (unpadded)."""
        return self._f_rows

    @property
    def delays(self) -> tuple[int, ...]:
        """``nkᵢ`` per input, always a tuple."""
        return self._nk

    @property
    def nb(self) -> tuple[int, ...]:
        """Number of B coefficients per input (after the delay zeros)."""
        return tuple(r.size - k for r, k in zip(self._b_rows, self._nk, strict=True))

    @property
    def nf(self) -> tuple[int, ...]:
        """Order of F per input."""
        return tuple(r.size - 1 for r in self._f_rows)

    @property
    def orders(self) -> dict[str, Any]:
        """MATLAB orders ``na nb nc nd nf nk`` (nb, nf, nk as ints for one input, else lists)."""

        def one(t: tuple[int, ...]) -> int | list[int]:
            return t[0] if len(t) == 1 else list(t)

        return {
            "na": self.A.size - 1,
            "nb": one(self.nb),
            "nc": self.C.size - 1,
            "nd": self.D.size - 1,
            "nf": one(self.nf),
            "nk": one(self._nk),
        }

    @property
    def n_params(self) -> int:
        """Number of free parameters ``d`` = na + Σnb + nc + nd + Σnf."""
        return self.A.size - 1 + sum(self.nb) + self.C.size - 1 + self.D.size - 1 + sum(self.nf)

    def parameters(self) -> FloatArray:
        """Free parameters in MATLAB order: a, b (per input), c, d, f (per input)."""
        parts = [self.A[1:]]
        parts += [r[k:] for r, k in zip(self._b_rows, self._nk, strict=True)]
        parts += [self.C[1:], self.D[1:]]
        parts += [r[1:] for r in self._f_rows]
        return np.concatenate(parts)

    def std(self) -> FloatArray | None:
        """Standard deviations of :meth:`parameters` (``None`` without a covariance)."""
        if self.covariance is None:
            return None
        return np.sqrt(np.clip(np.diag(self.covariance), 0.0, None))

    # ------------------------------------------------------------------ responses
    def _u(self, u: ArrayLike, n: int | None = None) -> FloatArray:
        arr = np.asarray(u, dtype=np.float64)
        if n is None:
            n = arr.shape[0] if arr.ndim >= 1 else 0
        uu = as_inputs(arr, n)
        if uu.shape[1] != self.n_inputs:
            raise InputError(
                f"u must have {self.n_inputs} input column(s) for this model, got shape {arr.shape}"
            )
        return uu

    def _gu(self, u: FloatArray) -> FloatArray:
        """Σᵢ Bᵢ/(A·Fᵢ)·uᵢ."""
        out = np.zeros(u.shape[0])
        for i, (b, f) in enumerate(zip(self._b_rows, self._f_rows, strict=True)):
            out += bfilter(b, np.convolve(self.A, f), u[:, i])
        return out

    def simulate(self, u: ArrayLike, e: ArrayLike | None = None) -> FloatArray:
        """Simulate the output from zero initial conditions.

        ``y = Σᵢ Bᵢ/(A·Fᵢ)·uᵢ + C/(A·D)·e`` (``e = 0`` when not given).

        Parameters
        ----------
        u : array_like, shape (n_samples,) or (n_samples, n_inputs)
        e : array_like, shape (n_samples,), optional
            Innovation sequence.

        Returns
        -------
        ndarray, shape (n_samples,)
        """
        uu = self._u(u)
        y = self._gu(uu)
        if e is not None:
            ee = as_output(e, "e")
            if ee.size != y.size:
                raise InputError(f"e must have {y.size} samples like u, got {ee.size}")
            y += lfilter(self.C, np.convolve(self.A, self.D), ee)
        return y

    def predict(
        self, y: ArrayLike, u: ArrayLike, horizon: int | None = 1, *, initial: str = "zero"
    ) -> FloatArray:
        """k-step-ahead prediction ``ŷ(t | t − k)``.

        With ``H = C/(A·D)`` and ``F_k`` the first ``k`` impulse-response terms of ``H``,
        ``ŷ = F_k·D/C·Σ Bᵢ/Fᵢ·uᵢ + (1 − F_k·D·A/C)·y`` (Ljung eq. 3.31). ``horizon=None`` (or
        ``inf``) is pure simulation.

        Parameters
        ----------
        y : array_like, shape (n_samples,)
        u : array_like, shape (n_samples,) or (n_samples, n_inputs)
        horizon : int or None
            Prediction horizon ``k >= 1`` in samples.
        initial : {"zero", "estimate"}
            Filters at rest, or the least-squares initial state (free response fitted to
            ``y − ŷ``, as MATLAB ``compare`` with ``InitialCondition="e"``).

        Returns
        -------
        ndarray, shape (n_samples,)
        """
        from axlebox.process.sysid.initial import INITIAL, FreeResponse, free_basis

        if initial not in INITIAL:
            raise InputError(f"initial must be one of {list(INITIAL)}, got {initial!r}")
        yy = as_output(y)
        uu = self._u(u, yy.size)
        one = np.ones(1)
        if horizon is None or horizon == np.inf:
            sim = self._gu(uu)
            if initial == "zero":
                return sim
            specs = []
            for b, f in zip(self._b_rows, self._f_rows, strict=True):
                af = np.convolve(self.A, f)
                specs.append((one, af, max(b.size, af.size) - 1))
            return sim + FreeResponse(free_basis(specs, yy.size)).fit(yy - sim)
        if isinstance(horizon, bool) or int(horizon) != horizon or horizon < 1:
            raise InputError(f"horizon must be an integer >= 1 or None, got {horizon!r}")
        k = int(horizon)
        imp = np.zeros(k)
        imp[0] = 1.0
        fk = lfilter(self.C, np.convolve(self.A, self.D), imp)
        fkd = np.convolve(fk, self.D)
        fa = np.convolve(fkd, self.A)
        out = yy - lfilter(fa, self.C, yy)
        specs = [(one, self.C, max(fa.size, self.C.size) - 1)]
        for i, (b, f) in enumerate(zip(self._b_rows, self._f_rows, strict=True)):
            fb, cf = np.convolve(fkd, b), np.convolve(self.C, f)
            out += bfilter(fb, cf, uu[:, i])
            specs.append((one, cf, max(fb.size, cf.size) - 1))
        if initial == "estimate":
            out += FreeResponse(free_basis(specs, yy.size)).fit(yy - out)
        return out

    def residuals(self, y: ArrayLike, u: ArrayLike) -> FloatArray:
        """One-step prediction errors ``e = D/C·(A·y − Σ Bᵢ/Fᵢ·uᵢ)`` (zero initial conditions)."""
        yy = as_output(y)
        uu = self._u(u, yy.size)
        v = lfilter(self.A, [1.0], yy)
        for i, (b, f) in enumerate(zip(self._b_rows, self._f_rows, strict=True)):
            v -= bfilter(b, f, uu[:, i])
        return lfilter(self.D, self.C, v)

    def frequency_response(self, omega: ArrayLike | None = None, *, n: int = 512) -> FreqResponse:
        """Frequency response at angular frequencies ``omega`` (rad/s).

        Default: ``n`` points from 0 to the Nyquist frequency ``π/Ts``.
        """
        w = (
            np.linspace(0.0, np.pi / self.Ts, n)
            if omega is None
            else np.asarray(omega, dtype=np.float64).reshape(-1)
        )
        zinv = np.exp(-1j * w * self.Ts)
        a = _polyval_zinv(self.A, zinv)
        g = np.array(
            [
                _polyval_zinv(b, zinv) / (a * _polyval_zinv(f, zinv))
                for b, f in zip(self._b_rows, self._f_rows, strict=True)
            ]
        )
        h = _polyval_zinv(self.C, zinv) / (a * _polyval_zinv(self.D, zinv))
        return FreqResponse(omega=w, G=g, H=h)

    # ------------------------------------------------------------------ poles, zeros
    def poles(self, which: str = "all") -> NDArray[np.complex128]:
        """Poles in z.

        Parameters
        ----------
        which : {"all", "io", "noise"}
            ``"all"`` (MATLAB ``pole``): roots of A, every Fᵢ and D; ``"io"``: of A and the Fᵢ
            (the input-output part); ``"noise"``: of A and D.
        """
        picks: dict[str, Callable[[], list[FloatArray]]] = {
            "all": lambda: [self.A, *self._f_rows, self.D],
            "io": lambda: [self.A, *self._f_rows],
            "noise": lambda: [self.A, self.D],
        }
        if which not in picks:
            raise InputError(f"which must be one of {sorted(picks)}, got {which!r}")
        return np.concatenate([_roots(p) for p in picks[which]()])

    def zeros(self, input: int = 0) -> NDArray[np.complex128]:
        """Finite zeros in z of ``Bᵢ`` (the delay zeros at infinity are not counted)."""
        if not 0 <= input < self.n_inputs:
            raise InputError(f"input must be in 0..{self.n_inputs - 1}, got {input}")
        return _roots(self._b_rows[input])

    def damp(self, which: str = "all") -> PoleInfo:
        """Poles with natural frequency (rad/s) and damping ratio, as MATLAB ``damp``."""
        return damp(self.poles(which), self.Ts)

    def is_stable(self, which: str = "all") -> bool:
        """Whether every pole lies strictly inside the unit circle."""
        p = self.poles(which)
        return bool(np.all(np.abs(p) < 1.0))

    # ------------------------------------------------------------------ interop
    def dynamics(self, input: int = 0) -> Dynamics:
        """``Bᵢ`` (with its delay zeros), ``A·Fᵢ`` and ``nkᵢ`` of one input, for inversion."""
        if not 0 <= input < self.n_inputs:
            raise InputError(f"input must be in 0..{self.n_inputs - 1}, got {input}")
        return Dynamics(
            numerator=self._b_rows[input].copy(),
            denominator=np.convolve(self.A, self._f_rows[input]),
            nk=self._nk[input],
            Ts=self.Ts,
        )

    def to_ba(self, input: int = 0, *, noise: bool = False) -> tuple[FloatArray, FloatArray]:
        """``(b, a)`` for :func:`scipy.signal.lfilter` / ``dlti``.

        ``b = Bᵢ`` and ``a = A·Fᵢ`` (or ``b = C``, ``a = A·D`` with ``noise=True``), zero-padded to
        equal length so that the arrays read the same in q⁻¹ (``lfilter``) and in z (``dlti``,
        ``tf2zpk``).
        """
        if noise:
            b, a = self.C.copy(), np.convolve(self.A, self.D)
        else:
            if not 0 <= input < self.n_inputs:
                raise InputError(f"input must be in 0..{self.n_inputs - 1}, got {input}")
            b = self._b_rows[input].copy()
            a = np.convolve(self.A, self._f_rows[input])
        n = max(b.size, a.size)
        return np.pad(b, (0, n - b.size)), np.pad(a, (0, n - a.size))

    def to_control(self, *, noise: bool = False) -> Any:
        """``control.TransferFunction`` with ``dt=Ts`` (1 output × n_inputs, or the noise model)."""
        import control

        if noise:
            b, a = self.to_ba(noise=True)
            return control.TransferFunction(b, a, dt=self.Ts)
        nums, dens = [], []
        for i in range(self.n_inputs):
            b, a = self.to_ba(i)
            nums.append(b)
            dens.append(a)
        if self.n_inputs == 1:
            return control.TransferFunction(nums[0], dens[0], dt=self.Ts)
        return control.TransferFunction([nums], [dens], dt=self.Ts)

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable dict (never pickle); :meth:`from_dict` reads it back."""
        from axlebox import __version__

        return {
            "schema": SCHEMA,
            "software_version": __version__,
            "structure": self.structure,
            "orders": self.orders,
            "Ts": self.Ts,
            "A": self.A.tolist(),
            "B": [r.tolist() for r in self._b_rows],
            "C": self.C.tolist(),
            "D": self.D.tolist(),
            "F": [r.tolist() for r in self._f_rows],
            "nk": list(self._nk),
            "noise_variance": None if np.isnan(self.noise_variance) else self.noise_variance,
            "covariance": None if self.covariance is None else self.covariance.tolist(),
            "report": None if self.report is None else self.report.to_dict(),
            "input_names": None if self.input_names is None else list(self.input_names),
            "output_name": self.output_name,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> PolyModel:
        """Rebuild a model from :meth:`to_dict` output; ConfigError if it is not one."""
        if not isinstance(data, dict) or data.get("schema") != SCHEMA:
            got = data.get("schema") if isinstance(data, dict) else type(data).__name__
            raise ConfigError(f"not a polynomial model: expected schema {SCHEMA!r}, got {got!r}")
        try:
            rep = data.get("report")
            nv = data.get("noise_variance")
            names = data.get("input_names")
            return cls(
                A=np.asarray(data["A"], dtype=float),
                B=[np.asarray(r, dtype=float) for r in data["B"]],
                C=np.asarray(data["C"], dtype=float),
                D=np.asarray(data["D"], dtype=float),
                F=[np.asarray(r, dtype=float) for r in data["F"]],
                nk=tuple(data["nk"]),
                Ts=float(data["Ts"]),
                noise_variance=float("nan") if nv is None else float(nv),
                covariance=None
                if data.get("covariance") is None
                else np.asarray(data["covariance"]),
                report=None if rep is None else FitReport(**rep),
                structure=str(data.get("structure", "pem")),
                input_names=None if names is None else tuple(names),
                output_name=data.get("output_name"),
            )
        except (KeyError, TypeError) as err:
            raise ConfigError(f"polynomial model dict is incomplete or malformed: {err}") from err

    def replace(self, **changes: Any) -> PolyModel:
        """A copy with some fields changed (as :func:`dataclasses.replace`)."""
        kw: dict[str, Any] = {
            "A": self.A,
            "B": list(self._b_rows),
            "C": self.C,
            "D": self.D,
            "F": list(self._f_rows),
            "nk": self._nk,
            "Ts": self.Ts,
            "noise_variance": self.noise_variance,
            "covariance": self.covariance,
            "report": self.report,
            "structure": self.structure,
            "input_names": self.input_names,
            "output_name": self.output_name,
        }
        kw.update(changes)
        return PolyModel(**kw)

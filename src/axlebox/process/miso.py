r"""Multi-channel inverse: every accelerometer at once → one force or irregularity.

A directly identified, two-sided (batch) linear inverse, regularised:

.. math::

    \hat u(t) = \bar u + \sum_{c}\sum_{k} \sum_{l=-L}^{L} \theta_{c,k,l}\, f_{c,k}(t + l)

over channels ``c`` (axle boxes and frame, 3 axes each, optionally the gyro) and feature kinds
``k`` of each channel, fitted by ridge regression (standardised features, penalty
``λ·N·‖θ‖²``) on identification rides, rides kept whole.

Feature kinds (``FEATURES``):

``acc``
    the channel itself, mean removed — with ``kinds=("acc",)`` and a long ``L`` this is the
    naive two-sided FIR least-squares inverse (the floor every method must beat);
``vel`` / ``disp``
    its first and second integrals through a zero-phase Butterworth high-pass at
    ``highpass_hz`` (no drift): the suspension forces that carry most of a contact force's
    variance are stiffness × relative displacement + damping × relative velocity of axle box
    and car body, which a short FIR of accelerations cannot represent;
``vel_v``
    ``vel`` divided by the speed relative to ``speed_ref``: Kalker's creep forces scale with
    lateral velocity over speed, ``Y = −f₂₂(ẏ/V − ψ)``.

The physics behind the choice: a wheel end obeys ``Q = m_u·a_z + F_s`` exactly; ``F_s`` is a
linear function of relative displacement and velocity, which these features span.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import signal

from axlebox.errors import InputError

__all__ = [
    "FEATURES",
    "FeatureSpec",
    "MisoInverse",
    "NormalEquations",
    "base_features",
    "feature_matrix",
    "fit_miso",
    "normal_equations",
]

FloatArray = NDArray[np.float64]
FEATURES = ("acc", "vel", "disp", "vel_v")


@dataclass(frozen=True)
class FeatureSpec:
    """What the inverse looks at: channels, feature kinds, lags, integrator high-pass."""

    channels: tuple[str, ...]
    kinds: tuple[str, ...] = ("acc", "vel", "disp", "vel_v")
    lags: int = 10
    highpass_hz: float = 0.3
    speed_ref: float = 20.0
    #: |speed| is clamped to this range (m/s) in ``vel_v``: the identification rides' speeds,
    #: so stops and crawling do not extrapolate the 1/V scaling far outside what was fitted
    speed_range: tuple[float, float] = (1.0, 100.0)

    def __post_init__(self) -> None:
        if not self.channels:
            raise InputError("a multi-channel inverse needs at least one channel")
        bad = [k for k in self.kinds if k not in FEATURES]
        if bad or not self.kinds:
            raise InputError(f"feature kinds must be among {', '.join(FEATURES)}, got {bad}")
        if self.lags < 0:
            raise InputError(f"lags must be >= 0, got {self.lags}")
        if not self.highpass_hz > 0:
            raise InputError(f"highpass_hz must be positive, got {self.highpass_hz}")

    @property
    def n_features(self) -> int:
        """Columns of the regression matrix."""
        return len(self.channels) * len(self.kinds) * (2 * self.lags + 1)

    def to_dict(self) -> dict[str, Any]:
        return {
            "channels": list(self.channels),
            "kinds": list(self.kinds),
            "lags": self.lags,
            "highpass_hz": self.highpass_hz,
            "speed_ref": self.speed_ref,
            "speed_range": list(self.speed_range),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> FeatureSpec:
        lo, hi = d.get("speed_range", (1.0, 100.0))
        return cls(
            channels=tuple(d["channels"]),
            kinds=tuple(d["kinds"]),
            lags=int(d["lags"]),
            highpass_hz=float(d["highpass_hz"]),
            speed_ref=float(d["speed_ref"]),
            speed_range=(float(lo), float(hi)),
        )


def _integrate(x: FloatArray, fs: float, highpass_hz: float) -> FloatArray:
    """High-passed running integral (zero phase), column-wise."""
    sos = signal.butter(2, highpass_hz, "highpass", fs=fs, output="sos")
    padlen = min(x.shape[0] - 1, 3 * int(fs / highpass_hz))
    return np.asarray(signal.sosfiltfilt(sos, np.cumsum(x, axis=0) / fs, axis=0, padlen=padlen))


def feature_matrix(
    channels: Mapping[str, ArrayLike], speed: ArrayLike, spec: FeatureSpec, *, fs: float
) -> FloatArray:
    """The (n, spec.n_features) regression matrix of one ride (zeros beyond its ends).

    Parameters
    ----------
    channels
        Signal name → (n,) array for every ``spec.channels`` entry; no NaN (fill gaps first).
    speed
        Forward speed per sample, m/s, shape (n,) (used by ``vel_v``).
    fs
        Sample rate, Hz.
    """
    base = base_features(channels, speed, spec, fs=fs)
    n, k = base.shape
    out = np.zeros((n, k * (2 * spec.lags + 1)))
    for i, lag in enumerate(range(-spec.lags, spec.lags + 1)):
        cols = slice(i * k, (i + 1) * k)
        if lag >= 0:
            out[: n - lag, cols] = base[lag:]
        else:
            out[-lag:, cols] = base[: n + lag]
    return out


def base_features(
    channels: Mapping[str, ArrayLike], speed: ArrayLike, spec: FeatureSpec, *, fs: float
) -> FloatArray:
    """The (n, channels × kinds) features before lagging: column block ``kinds[j]`` holds every
    channel's feature of that kind. :func:`feature_matrix` is this at every lag."""
    missing = [c for c in spec.channels if c not in channels]
    if missing:
        raise InputError(f"ride lacks the channels {', '.join(missing)} the inverse needs")
    x = np.column_stack([np.asarray(channels[c], dtype=np.float64) for c in spec.channels])
    n = x.shape[0]
    if n <= 2 * spec.lags + 2:
        raise InputError(f"ride too short for {spec.lags} lags: {n} samples")
    if not np.isfinite(x).all():
        raise InputError("channels contain NaN or inf; fill gaps before building features")
    v = np.asarray(speed, dtype=np.float64)
    if v.shape != (n,):
        raise InputError(f"speed must have shape ({n},), got {v.shape}")
    x = x - x.mean(axis=0)
    blocks: dict[str, FloatArray] = {"acc": x}
    if {"vel", "disp", "vel_v"} & set(spec.kinds):
        blocks["vel"] = _integrate(x, fs, spec.highpass_hz)
        blocks["disp"] = _integrate(blocks["vel"], fs, spec.highpass_hz)
        lo, hi = spec.speed_range
        speed_abs = np.clip(np.abs(np.nan_to_num(v, nan=spec.speed_ref)), max(lo, 1e-3), hi)
        ratio = spec.speed_ref / speed_abs
        blocks["vel_v"] = blocks["vel"] * ratio[:, None]
    return np.hstack([blocks[k] for k in spec.kinds])


@dataclass(frozen=True)
class MisoInverse:
    """A fitted multi-channel inverse; ``apply`` reconstructs the target of one ride."""

    spec: FeatureSpec
    coef: FloatArray
    scale: FloatArray
    offset: float
    ridge: float
    target: str

    def apply(
        self, channels: Mapping[str, ArrayLike], speed: ArrayLike, *, fs: float
    ) -> FloatArray:
        """Reconstructed target, shape (n,).

        Memory stays (n, 2L+1): the base features are weighted once per lag, then shifted and
        summed — the same numbers as :meth:`apply_features` of the full lagged matrix, which
        would hold (n, channels × kinds × (2L+1)) (≈ 13 GB for an hour of 18 channels).
        """
        base = base_features(channels, speed, self.spec, fs=fs)
        n, k = base.shape
        n_lags = 2 * self.spec.lags + 1
        weights = (self.coef / self.scale).reshape(n_lags, k).T  # (k, n_lags)
        z = base @ weights  # z[t, i]: lag i's contribution evaluated at time t + lag_i
        u = np.full(n, self.offset)
        for i, lag in enumerate(range(-self.spec.lags, self.spec.lags + 1)):
            if lag >= 0:
                u[: n - lag] += z[lag:, i]
            else:
                u[-lag:] += z[: n + lag, i]
        return u

    def apply_features(self, features: FloatArray) -> FloatArray:
        """Reconstructed target from a precomputed :func:`feature_matrix`."""
        return np.asarray(self.offset + (features / self.scale) @ self.coef)

    def to_dict(self) -> dict[str, Any]:
        return {
            "spec": self.spec.to_dict(),
            "coef": self.coef.tolist(),
            "scale": self.scale.tolist(),
            "offset": self.offset,
            "ridge": self.ridge,
            "target": self.target,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> MisoInverse:
        spec = FeatureSpec.from_dict(d["spec"])
        coef = np.asarray(d["coef"], dtype=np.float64)
        scale = np.asarray(d["scale"], dtype=np.float64)
        if coef.shape != (spec.n_features,) or scale.shape != coef.shape:
            raise InputError(
                f"coefficients must have shape ({spec.n_features},), got "
                f"{coef.shape} and {scale.shape}"
            )
        return cls(spec, coef, scale, float(d["offset"]), float(d["ridge"]), str(d["target"]))


@dataclass(frozen=True)
class NormalEquations:
    """Standardised normal equations of one feature spec over whole rides, for many targets.

    The Gram matrix depends on the features only, so every target and every ridge value share
    it: build once, :meth:`solve` many times.
    """

    spec: FeatureSpec
    gram: FloatArray  # Φₙᵀ Φₙ with standardised columns
    rhs: Mapping[str, FloatArray]  # Φₙᵀ (u − ū_ride) per target
    scale: FloatArray
    means: Mapping[str, float]
    n: int

    def solve(self, target: str, ridge: float) -> MisoInverse:
        """The inverse of ``target`` for penalty ``ridge`` (λ in ``‖Φθ − u‖² + λN‖θ‖²``)."""
        if ridge < 0:
            raise InputError(f"ridge must be >= 0, got {ridge}")
        g = self.gram.copy()
        g[np.diag_indices_from(g)] += ridge * self.n
        try:
            coef = np.asarray(np.linalg.solve(g, self.rhs[target]), dtype=np.float64)
        except np.linalg.LinAlgError as err:
            raise InputError(
                "the identification rides do not determine the inverse (singular "
                "normal equations); raise the ridge or add rides"
            ) from err
        return MisoInverse(self.spec, coef, self.scale, self.means[target], float(ridge), target)


def normal_equations(
    rides: Iterable[tuple[FloatArray, Mapping[str, ArrayLike]]],
    spec: FeatureSpec,
) -> NormalEquations:
    """Accumulate the normal equations in one pass, ride by ride (one ride in memory at a time).

    Parameters
    ----------
    rides
        ``(feature_matrix, {target name: (n_ride,) input})`` per identification ride; every ride
        names the same targets. The raw sums are accumulated and standardised at the end
        (``Φₙ = Φ·D⁻¹``, ``D = diag(σ)``: ``ΦₙᵀΦₙ = D⁻¹ΦᵀΦD⁻¹``).
    """
    p = spec.n_features
    gram = np.zeros((p, p))
    rhs: dict[str, FloatArray] = {}
    sums: dict[str, float] = {}
    s1 = np.zeros(p)
    s2 = np.zeros(p)
    n_total = 0
    for f, targets in rides:
        if f.shape[1] != p:
            raise InputError(f"feature matrix must have {p} columns, got {f.shape[1]}")
        if rhs and set(targets) != set(rhs):
            raise InputError(f"every ride must name the same targets, got {sorted(targets)}")
        gram += f.T @ f
        s1 += f.sum(axis=0)
        s2 += (f * f).sum(axis=0)
        n_total += f.shape[0]
        for name, values in targets.items():
            u = np.asarray(values, dtype=np.float64)
            if u.shape != (f.shape[0],):
                raise InputError(f"target {name!r} must have shape ({f.shape[0]},), got {u.shape}")
            if not np.isfinite(u).all():
                raise InputError(f"target {name!r} contains NaN or inf")
            rhs[name] = rhs.get(name, np.zeros(p)) + f.T @ (u - u.mean())
            sums[name] = sums.get(name, 0.0) + float(u.sum())
    if n_total == 0:
        raise InputError("no identification rides")
    scale = np.sqrt(np.maximum(s2 / n_total - (s1 / n_total) ** 2, 0.0))
    scale[scale == 0] = 1.0
    gram /= np.outer(scale, scale)
    rhs = {name: r / scale for name, r in rhs.items()}
    means = {name: total / n_total for name, total in sums.items()}
    return NormalEquations(spec, gram, rhs, scale, means, n_total)


def fit_miso(
    rides: Sequence[tuple[Mapping[str, ArrayLike], ArrayLike, ArrayLike]],
    spec: FeatureSpec,
    *,
    ridge: float = 1e-4,
    fs: float,
    target: str = "u",
) -> MisoInverse:
    """Fit a multi-channel inverse of one target on whole identification rides.

    Parameters
    ----------
    rides
        ``(channels, speed, u)`` per ride: the channel arrays, the speed and the measured (or
        true) input to reconstruct, each (n_ride,).
    ridge
        λ in ``min ‖Φθ − u‖² + λ·N·‖θ‖²`` with standardised columns of Φ.
    """
    if not rides:
        raise InputError("no identification rides")
    ne = normal_equations(
        ((feature_matrix(ch, v, spec, fs=fs), {target: u}) for ch, v, u in rides), spec
    )
    return ne.solve(target, ridge)

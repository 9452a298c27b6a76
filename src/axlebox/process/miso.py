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

Corner kinds (``CORNER_FEATURES``, the ``narx`` method: regressors that are nonlinear functions of
the measured signals, fitted linearly in the parameters, in the spirit of MATLAB's ``nlarx``). Per
axle box ``i`` (``corners``, at ``x_i`` forward and ``y_i`` left of the car body's CG) the
relative velocity and displacement between the axle box and the car body above it, the body's
motion there from the frame IMU at ``frame_x`` (``frame.acc.z = z̈_c − x_f·θ̈ + g``,
``frame.gyro.y = θ̇``, ``frame.gyro.x = φ̇``; the body's vertical at (x, y) is ``z_c − x·θ + y·φ``):

.. math::

    Δv_i = ∫(a_{z,i} − a_{z,f}) − (x_f − x_i)\,θ̇ − y_i\,φ̇, \qquad Δd_i = ∫Δv_i

(the same zero-phase high-passed integrator, by the trapezoidal rule; the gyro through the
same high-pass), then

``rel_vel`` / ``rel_disp``
    ``Δv_i`` and ``Δd_i``;
``friction``
    ``tanh(Δv_i/ε)`` for every ``ε`` in ``widths``: a Lenoir damper's friction force
    ``μ·|F_spring|·tanh(Δv/ε)`` at the static spring force;
``friction_disp``
    ``Δd_i·tanh(Δv_i/ε)``: its part that grows with the dynamic spring force;
``stage``
    ``max(Δd_i − c, 0)`` and ``max(−Δd_i − c, 0)`` for every ``c`` in ``stages``: a second
    spring stage (or a bump stop) engaging ``c`` beyond the mean deflection;
``creep``
    ``vel_v`` of the axle box's lateral acceleration times ``Δd_i``: Kalker's creep force
    scaled with the wheel load, ``f₂₂·(Q/Q₀)^{2/3}·ẏ/V``, to first order in the load.

A corner kind's block has one column per corner (per width, per stage and side) instead of one
per channel; the nonlinear ones are mean-removed per ride like the channels.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.lib.stride_tricks import as_strided
from numpy.typing import ArrayLike, NDArray

from axlebox.errors import InputError
from axlebox.ingest import RideTable
from axlebox.process.crossval import ride_stats
from axlebox.process.invert import butter_sos, zero_phase
from axlebox.process.tables import Memo, RideCache, ride_speed
from axlebox.signals import AXLEBOXES, SPEED

__all__ = [
    "ALL_FEATURES",
    "CORNER_FEATURES",
    "FEATURES",
    "FRAME_CHANNELS",
    "SPEED_MAX",
    "FeatureSpec",
    "LaggedFeatures",
    "MisoInverse",
    "NormalEquations",
    "base_features",
    "corner_motion",
    "corner_spec",
    "feature_blocks",
    "feature_matrix",
    "fit_miso",
    "lagged_features",
    "normal_equations",
    "speed_for",
]

FloatArray = NDArray[np.float64]
FEATURES = ("acc", "vel", "disp", "vel_v")
#: m/s: the top of the speed scaling's range (360 km/h); 1/V only shrinks toward it
SPEED_MAX = 100.0
CORNER_FEATURES = ("rel_vel", "rel_disp", "friction", "friction_disp", "stage", "creep")
ALL_FEATURES = FEATURES + CORNER_FEATURES
#: The frame IMU channels the corner kinds read (bounce acceleration, pitch and roll rate)
FRAME_CHANNELS = ("frame.acc.z", "frame.gyro.y", "frame.gyro.x")
#: Largest lever arm (m) and friction width (m/s) / stage offset (m) a spec may hold
_MAX_ARM = 50.0
_MAX_WIDTH = 1.0
#: Most rows per chunk of the inverses' matrix products, and the numbers (float64) a chunk's
#: features and products may hold together (4 MB: they stay in cache); at most _WIDTH product
#: columns (inverses × lags) per pass
_ROWS = 8192
_PRODUCTS = 1 << 19
_WIDTH = 512
#: Periods of the integrators' high-pass corner a window's context spans: their zero-phase
#: filters forget the window's cut to below 1e-9 of the signal well within it
SETTLE_PERIODS = 10.0


@dataclass(frozen=True)
class FeatureSpec:
    """What the inverse looks at: channels, feature kinds, lags, integrator high-pass, and for
    the corner kinds the axle boxes' positions (so a reconstruction needs no vehicle file)."""

    channels: tuple[str, ...]
    kinds: tuple[str, ...] = ("acc", "vel", "disp", "vel_v")
    lags: int = 10
    highpass_hz: float = 0.3
    speed_ref: float = 20.0
    #: |speed| is clamped to this range (m/s) in ``vel_v`` and ``creep``; ``fit`` sets the low
    #: end to the identification rides' slowest speed, so stops and crawling do not extrapolate
    #: the 1/V scaling far outside what was fitted, and the high end to :data:`SPEED_MAX`
    speed_range: tuple[float, float] = (1.0, SPEED_MAX)
    #: axle-box channel prefixes of the corner kinds (``axlebox_fl`` …), with their positions
    #: from the car body's CG: ``corner_x`` forward, ``corner_y`` left (m)
    corners: tuple[str, ...] = ()
    corner_x: tuple[float, ...] = ()
    corner_y: tuple[float, ...] = ()
    #: the frame IMU's position forward of the CG (m)
    frame_x: float = 0.0
    #: ε of the ``friction`` kinds (m/s) and the offsets c of the ``stage`` kind (m)
    widths: tuple[float, ...] = (0.001, 0.003, 0.01)
    stages: tuple[float, ...] = (0.005, 0.01, 0.015)

    def __post_init__(self) -> None:
        if not self.channels:
            raise InputError("a multi-channel inverse needs at least one channel")
        bad = [k for k in self.kinds if k not in ALL_FEATURES]
        if bad or not self.kinds or len(set(self.kinds)) != len(self.kinds):
            raise InputError(
                f"feature kinds must be among {', '.join(ALL_FEATURES)} (each once), "
                f"got {list(self.kinds)}"
            )
        if self.lags < 0:
            raise InputError(f"lags must be >= 0, got {self.lags}")
        if not self.highpass_hz > 0:
            raise InputError(f"highpass_hz must be positive, got {self.highpass_hz}")
        self._check_corners()

    def _check_corners(self) -> None:
        nc = len(self.corners)
        if len(self.corner_x) != nc or len(self.corner_y) != nc:
            raise InputError(
                f"corner_x and corner_y need one position per corner ({nc}), got "
                f"{len(self.corner_x)} and {len(self.corner_y)}"
            )
        arms = (*self.corner_x, *self.corner_y, self.frame_x)
        if not all(isinstance(a, int | float) and abs(a) <= _MAX_ARM for a in arms):
            raise InputError(f"lever arms must be finite, within ±{_MAX_ARM:g} m, got {arms}")
        for name, values in (("widths", self.widths), ("stages", self.stages)):
            low = 0.0 if name == "stages" else 1e-6
            if not values or not all(low <= v <= _MAX_WIDTH for v in values):
                raise InputError(
                    f"{name} must be a non-empty list of numbers in [{low:g}, {_MAX_WIDTH:g}], "
                    f"got {list(values)}"
                )
        if not self.has_corner_kinds:
            return
        if not nc:
            raise InputError(
                f"feature kinds {', '.join(k for k in self.kinds if k in CORNER_FEATURES)} "
                f"need the corners (axle boxes) and their positions"
            )
        needed = [*FRAME_CHANNELS, *(f"{c}.acc.z" for c in self.corners)]
        if "creep" in self.kinds:
            needed += [f"{c}.acc.y" for c in self.corners]
        missing = [c for c in needed if c not in self.channels]
        if missing:
            raise InputError(f"the corner kinds need the channels {', '.join(missing)}")

    @property
    def has_corner_kinds(self) -> bool:
        return any(k in CORNER_FEATURES for k in self.kinds)

    def width(self, kind: str) -> int:
        """Columns of one kind's block in the base features (before lagging)."""
        nc = len(self.corners)
        return {
            "friction": nc * len(self.widths),
            "friction_disp": nc * len(self.widths),
            "stage": 2 * nc * len(self.stages),
        }.get(kind, nc if kind in CORNER_FEATURES else len(self.channels))

    @property
    def base_width(self) -> int:
        """Columns of the base features: every kind's block side by side."""
        return sum(self.width(k) for k in self.kinds)

    def offsets(self) -> dict[str, int]:
        """Where each kind's block starts in the base features."""
        out, at = {}, 0
        for k in self.kinds:
            out[k] = at
            at += self.width(k)
        return out

    @property
    def n_features(self) -> int:
        """Columns of the regression matrix."""
        return self.base_width * (2 * self.lags + 1)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "channels": list(self.channels),
            "kinds": list(self.kinds),
            "lags": self.lags,
            "highpass_hz": self.highpass_hz,
            "speed_ref": self.speed_ref,
            "speed_range": list(self.speed_range),
        }
        if self.corners:
            out |= {
                "corners": list(self.corners),
                "corner_x": list(self.corner_x),
                "corner_y": list(self.corner_y),
                "frame_x": self.frame_x,
                "widths": list(self.widths),
                "stages": list(self.stages),
            }
        return out

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> FeatureSpec:
        lo, hi = d.get("speed_range", (1.0, SPEED_MAX))
        defaults = cls.__dataclass_fields__

        def floats(key: str) -> tuple[float, ...]:
            if key not in d:
                return tuple(defaults[key].default)  # type: ignore[arg-type]
            return tuple(float(v) for v in d[key])

        return cls(
            channels=tuple(str(c) for c in d["channels"]),
            kinds=tuple(str(k) for k in d["kinds"]),
            lags=int(d["lags"]),
            highpass_hz=float(d["highpass_hz"]),
            speed_ref=float(d["speed_ref"]),
            speed_range=(float(lo), float(hi)),
            corners=tuple(str(c) for c in d.get("corners", ())),
            corner_x=tuple(float(v) for v in d.get("corner_x", ())),
            corner_y=tuple(float(v) for v in d.get("corner_y", ())),
            frame_x=float(d.get("frame_x", 0.0)),
            widths=floats("widths"),
            stages=floats("stages"),
        )


def corner_spec(
    channels: Sequence[str],
    vehicle: Any,
    *,
    corners: Sequence[str] = AXLEBOXES,
    **kw: Any,
) -> FeatureSpec:
    """A spec whose corner geometry is the vehicle's (:class:`axlebox.vehicle.Vehicle`): axle
    boxes fl, fr, rl, rr at ``x = ±wheelbase/2`` (+ front), ``y = ±suspension_half_spacing``
    (+ left), the frame IMU at ``geometry.frame_sensor_x``."""
    geo = vehicle.geometry
    a, b = geo.wheelbase / 2, geo.suspension_half_spacing
    pos = {"fl": (a, b), "fr": (a, -b), "rl": (-a, b), "rr": (-a, -b)}
    unknown = [c for c in corners if c.rpartition("_")[2] not in pos]
    if unknown:
        raise InputError(f"corners must end in _fl, _fr, _rl or _rr, got {unknown}")
    xy = [pos[c.rpartition("_")[2]] for c in corners]
    return FeatureSpec(
        tuple(channels),
        corners=tuple(corners),
        corner_x=tuple(float(x) for x, _ in xy),
        corner_y=tuple(float(y) for _, y in xy),
        frame_x=float(geo.frame_sensor_x),
        **kw,
    )


def _integrate(x: FloatArray, fs: float, highpass_hz: float) -> FloatArray:
    """High-passed running integral (zero phase), column-wise."""
    return _by_column(x, lambda c: np.cumsum(c, axis=0) / fs, fs, highpass_hz)


def _highpass(x: FloatArray, fs: float, highpass_hz: float) -> FloatArray:
    """The integrator's zero-phase high-pass alone, column-wise."""
    return _by_column(x, lambda c: c, fs, highpass_hz)


#: Samples per zero-phase filter call of :func:`_by_column` (32 MB): its padded copies stay
#: small on long rides, and a short ride's columns go through in one call
_FILTER_SAMPLES = 1 << 22


def _by_column(
    x: FloatArray, first: Callable[[FloatArray], FloatArray], fs: float, highpass_hz: float
) -> FloatArray:
    """``first`` (on a block of columns, down axis 0) then the zero-phase high-pass of each
    column, into one C-ordered array, a few columns per filter call (:data:`_FILTER_SAMPLES`:
    seven for an hour; the numbers are those of one call per column)."""
    sos = butter_sos(2, highpass_hz, "highpass", fs)
    padlen = min(x.shape[0] - 1, 3 * int(fs / highpass_hz))
    out = np.empty(x.shape)
    step = max(1, _FILTER_SAMPLES // max(x.shape[0], 1))
    for j in range(0, x.shape[1], step):
        cols = slice(j, j + step)
        out[:, cols] = zero_phase(sos, first(x[:, cols]), axis=0, padlen=padlen)
    return out


def corner_motion(x: FloatArray, spec: FeatureSpec, *, fs: float) -> tuple[FloatArray, FloatArray]:
    """Relative velocity and displacement (axle box − car body above it), (n, corners) each.

    ``x``: the (n, channels) matrix of ``spec.channels``, mean removed (module docstring).
    """
    col = {c: i for i, c in enumerate(spec.channels)}
    box = x[:, [col[f"{c}.acc.z"] for c in spec.corners]]
    a_f, w_pitch, w_roll = (x[:, col[c]] for c in FRAME_CHANNELS)
    rates = _highpass(np.column_stack([w_pitch, w_roll]), fs, spec.highpass_hz)
    pitch_arm = spec.frame_x - np.asarray(spec.corner_x)
    roll_arm = np.asarray(spec.corner_y)
    dv = (
        _trapezoid(box - a_f[:, None], fs, spec.highpass_hz)
        - np.outer(rates[:, 0], pitch_arm)
        - np.outer(rates[:, 1], roll_arm)
    )
    return dv, _trapezoid(dv, fs, spec.highpass_hz)


def _trapezoid(x: FloatArray, fs: float, highpass_hz: float) -> FloatArray:
    """:func:`_integrate` by the trapezoidal rule: no half-sample lead over the gyro's rates
    it is combined with (the rectangle rule's lead is 0.17 rad at 8 Hz and 150 Hz, which
    lags absorb in a linear fit but ``tanh(Δv/ε)`` would not)."""
    return _by_column(x, lambda c: np.cumsum(c, axis=0) / fs - c / (2 * fs), fs, highpass_hz)


#: The corner kinds that are nonlinear in the signals: mean-removed per ride, like the channels
_CENTRED = ("friction", "friction_disp", "stage", "creep")


def _corner_raw(
    x: FloatArray, ratio: Callable[[], FloatArray], spec: FeatureSpec, *, fs: float
) -> dict[str, FloatArray]:
    """The corner kinds' blocks (module docstring), before the nonlinear ones' means are
    removed."""
    dv, dd = corner_motion(x, spec, fs=fs)
    blocks: dict[str, FloatArray] = {"rel_vel": dv, "rel_disp": dd}
    kinds = set(spec.kinds)
    if {"friction", "friction_disp"} & kinds:  # [tanh(Δv/ε₁) … tanh(Δv/ε_w)], each × Δx
        c = dv.shape[1]
        friction = np.empty((dv.shape[0], c * len(spec.widths)))
        friction_disp = np.empty(friction.shape)
        for j, eps in enumerate(spec.widths):  # one width's temporaries at a time
            cols = slice(j * c, (j + 1) * c)
            np.tanh(dv / eps, out=friction[:, cols])
            np.multiply(dd, friction[:, cols], out=friction_disp[:, cols])
        blocks["friction"], blocks["friction_disp"] = friction, friction_disp
    if "stage" in kinds:
        blocks["stage"] = np.hstack(
            [np.maximum(s * dd - c, 0.0) for c in spec.stages for s in (1.0, -1.0)]
        )
    if "creep" in kinds:
        col = {c: i for i, c in enumerate(spec.channels)}
        lateral = _integrate(x[:, [col[f"{c}.acc.y"] for c in spec.corners]], fs, spec.highpass_hz)
        blocks["creep"] = lateral * ratio()[:, None] * dd
    return blocks


def _centred(
    blocks: dict[str, FloatArray], means: Mapping[str, FloatArray] | None = None
) -> dict[str, FloatArray]:
    """``blocks`` with the nonlinear kinds' ``means`` removed (default: their own)."""
    for k in _CENTRED:
        if k in blocks:
            blocks[k] = blocks[k] - (blocks[k].mean(axis=0) if means is None else means[k])
    return blocks


def feature_matrix(
    channels: Mapping[str, ArrayLike], speed: ArrayLike, spec: FeatureSpec, *, fs: float
) -> FloatArray:
    """The (n, spec.n_features) regression matrix of one ride (zeros beyond its ends).

    Parameters
    ----------
    channels
        Signal name → (n,) array for every ``spec.channels`` entry; no NaN (fill gaps first).
    speed
        Forward speed per sample, m/s, shape (n,) (used by ``vel_v`` and ``creep``).
    fs
        Sample rate, Hz.
    """
    return lagged_features(channels, speed, spec, fs=fs).whole()


@dataclass(frozen=True)
class LaggedFeatures:
    """:func:`feature_matrix` without the matrix: the base features and the lags, rows made
    on demand (a fit sums its statistics over row windows: an hour of ``narx`` features at
    every lag would be ~20 GB)."""

    base: FloatArray  # (n, k)
    lags: int

    @property
    def shape(self) -> tuple[int, int]:
        return (self.base.shape[0], self.base.shape[1] * (2 * self.lags + 1))

    def rows(self, rows: slice) -> FloatArray:
        """Rows ``rows`` (step 1) of the lagged matrix, zeros beyond the ride's ends."""
        n, k = self.base.shape
        a, b = rows.indices(n)[:2]
        out = np.zeros((max(b - a, 0), self.shape[1]))
        for i, lag in enumerate(range(-self.lags, self.lags + 1)):
            lo, hi = max(a + lag, 0), min(b + lag, n)  # the base rows this lag reads
            if lo < hi:
                out[lo - lag - a : hi - lag - a, i * k : (i + 1) * k] = self.base[lo:hi]
        return out

    def whole(self) -> FloatArray:
        return self.rows(slice(0, self.base.shape[0]))

    def columns(self, cols: slice) -> FloatArray:
        """Columns ``cols`` (step 1) of the lagged matrix over every row."""
        n, k = self.base.shape
        a, b = cols.indices(self.shape[1])[:2]
        out = np.zeros((n, max(b - a, 0)))
        for j in range(a, b):
            i, c = divmod(j, k)
            lag = i - self.lags
            if lag >= 0:
                out[: max(n - lag, 0), j - a] = self.base[lag:, c]
            else:
                out[min(-lag, n) :, j - a] = self.base[: max(n + lag, 0), c]
        return out


def lagged_features(
    channels: Mapping[str, ArrayLike], speed: ArrayLike, spec: FeatureSpec, *, fs: float
) -> LaggedFeatures:
    """:func:`feature_matrix`'s base features and lags (see :class:`LaggedFeatures`)."""
    return LaggedFeatures(base_features(channels, speed, spec, fs=fs), spec.lags)


def base_features(
    channels: Mapping[str, ArrayLike], speed: ArrayLike, spec: FeatureSpec, *, fs: float
) -> FloatArray:
    """The (n, ``spec.base_width``) features before lagging: column block ``kinds[j]`` holds every
    channel's (or corner's) feature of that kind. :func:`feature_matrix` is this at every lag."""
    return np.hstack(feature_blocks(channels, speed, spec, fs=fs))


def feature_blocks(
    channels: Mapping[str, ArrayLike], speed: ArrayLike, spec: FeatureSpec, *, fs: float
) -> list[FloatArray]:
    """:func:`base_features` as one (n, ``spec.width(kind)``) block per kind (no copy into one
    matrix: an hour of the narx features is 450 MB)."""
    x = _channel_matrix(channels, spec)
    _check_length(x.shape[0], spec)
    v = np.asarray(speed, dtype=np.float64)
    if v.shape != (x.shape[0],):
        raise InputError(f"speed must have shape ({x.shape[0]},), got {v.shape}")
    return _blocks(x, lambda: v, spec, fs, Memo())


def ride_blocks(cache: RideCache, spec: FeatureSpec) -> list[FloatArray]:
    """:func:`feature_blocks` of the cached ride (gaps bridged), each block computed once per
    ride: targets that share channels and integrators share their features. On a window of a
    ride (:meth:`~axlebox.process.tables.RideCache.windows`) the channels and the nonlinear
    kinds lose the whole ride's means, so the window's rows equal the whole ride's (given
    :meth:`MisoInverse.margin` rows of context)."""
    table = cache.table
    _check_length(len(table), spec)
    fs = table.rate_hz

    def corner() -> dict[str, FloatArray]:
        raw = _corner_of(cache, spec)
        if not cache.is_window:
            return _centred(raw)
        key = ("corner", _without_lags(spec), fs)
        means = cache.ride_mean(
            key, lambda w: {k: v for k, v in _corner_of(w, spec).items() if k in _CENTRED}
        )
        return _centred(raw, means)

    return _blocks(_ride_channels(cache, spec), _speed_of(cache), spec, fs, cache.memo, corner)


def _speed_of(cache: RideCache) -> Callable[[], FloatArray]:
    return lambda: cache.filled(SPEED)[0]  # as ride_speed(table), bridged over the whole ride


def _ride_channels(cache: RideCache, spec: FeatureSpec) -> FloatArray:
    """The cached ride's (n, channels) matrix of ``spec.channels``, the ride's means removed."""

    def make() -> FloatArray:
        channels = {c: cache.filled(c)[0] for c in spec.channels}
        if not cache.is_window:
            return _channel_matrix(channels, spec)
        means = np.array([cache.ride_channel_mean(c) for c in spec.channels])
        return _channel_matrix(channels, spec, means)

    return cache.memo(("channels", spec.channels), make)


def _corner_of(cache: RideCache, spec: FeatureSpec) -> dict[str, FloatArray]:
    """:func:`_corner_raw` of a cached ride (not kept: the centred blocks are)."""
    speed = _speed_of(cache)
    ratio = lambda: cache.memo(_ratio_key(spec), lambda: _speed_ratio(speed(), spec))  # noqa: E731
    return _corner_raw(_ride_channels(cache, spec), ratio, spec, fs=cache.table.rate_hz)


def _without_lags(spec: FeatureSpec) -> tuple[Any, ...]:
    return tuple(getattr(spec, f.name) for f in fields(spec) if f.name != "lags")


def _channel_matrix(
    channels: Mapping[str, ArrayLike], spec: FeatureSpec, means: FloatArray | None = None
) -> FloatArray:
    """The (n, channels) matrix of ``spec.channels``, checked, each channel's mean (or
    ``means``) removed."""
    missing = [c for c in spec.channels if c not in channels]
    if missing:
        raise InputError(f"ride lacks the channels {', '.join(missing)} the inverse needs")
    x = np.column_stack([np.asarray(channels[c], dtype=np.float64) for c in spec.channels])
    if not np.isfinite(x).all():
        raise InputError("channels contain NaN or inf; fill gaps before building features")
    return np.asarray(x - (x.mean(axis=0) if means is None else means))


def _check_length(n: int, spec: FeatureSpec) -> None:
    if n <= 2 * spec.lags + 2:
        raise InputError(f"ride too short for {spec.lags} lags: {n} samples")


def _ratio_key(spec: FeatureSpec) -> tuple[Any, ...]:
    return ("ratio", spec.speed_ref, spec.speed_range)


def _speed_ratio(v: FloatArray, spec: FeatureSpec) -> FloatArray:
    """``speed_ref / |v|``, the speed clamped to ``speed_range`` (NaN: ``speed_ref``)."""
    lo, hi = spec.speed_range
    speed_abs = np.clip(np.abs(np.nan_to_num(v, nan=spec.speed_ref)), max(lo, 1e-3), hi)
    return np.asarray(spec.speed_ref / speed_abs)


def _blocks(
    x: FloatArray,
    speed: Callable[[], FloatArray],
    spec: FeatureSpec,
    fs: float,
    once: Memo,
    corner: Callable[[], dict[str, FloatArray]] | None = None,
) -> list[FloatArray]:
    """Every kind's block of ``x`` (mean-removed channels), in ``spec.kinds`` order;
    ``once(key, make)`` keeps each block by what it depends on, so specs that differ only
    elsewhere share it; ``corner()`` makes the corner kinds' blocks (default: of ``x``, their
    nonlinear kinds' own means removed)."""
    kinds = set(spec.kinds)
    line = ("lin", spec.channels, spec.highpass_hz, fs)
    scaled = _ratio_key(spec)[1:]

    def ratio() -> FloatArray:  # once per ride and speed scaling, and only where used
        return once(_ratio_key(spec), lambda: _speed_ratio(speed(), spec))

    def vel() -> FloatArray:
        return once(("vel", *line), lambda: _integrate(x, fs, spec.highpass_hz))

    blocks: dict[str, FloatArray] = {"acc": x}
    if "vel" in kinds:
        blocks["vel"] = vel()
    if "disp" in kinds:
        blocks["disp"] = once(("disp", *line), lambda: _integrate(vel(), fs, spec.highpass_hz))
    if "vel_v" in kinds:
        blocks["vel_v"] = once(("vel_v", *line, *scaled), lambda: vel() * ratio()[:, None])
    if spec.has_corner_kinds:
        own = corner or (lambda: _centred(_corner_raw(x, ratio, spec, fs=fs)))
        blocks |= once(("corner", _without_lags(spec), fs), own)
    return [blocks[k] for k in spec.kinds]


def speed_for(table: RideTable, spec: FeatureSpec) -> FloatArray:
    """The ride's speed where the features use it (``vel_v``, ``creep``), else zeros."""
    if {"vel_v", "creep"} & set(spec.kinds):
        return ride_speed(table)
    return np.zeros(len(table))


@dataclass(frozen=True)
class MisoInverse:
    """A fitted multi-channel inverse (a :class:`~axlebox.process.targets.Reconstructor`):
    ``apply`` reconstructs the target of one ride table, ``apply_channels`` of raw arrays."""

    spec: FeatureSpec
    coef: FloatArray
    scale: FloatArray
    offset: float
    ridge: float
    target: str

    @property
    def needs(self) -> tuple[str, ...]:
        """The channels it reads."""
        return tuple(self.spec.channels)

    @property
    def reach(self) -> int:
        """Samples it looks ahead and back (its lags)."""
        return self.spec.lags

    def margin(self, fs: float) -> int:
        """Rows of context a window of a ride needs on either side for its own rows to equal
        the whole ride's: the lags, and where the features integrate, the zero-phase
        high-pass's settling (:data:`SETTLE_PERIODS` periods of its corner frequency)."""
        if set(self.spec.kinds) <= {"acc"}:
            return self.spec.lags
        return self.spec.lags + int(np.ceil(SETTLE_PERIODS * fs / self.spec.highpass_hz))

    def apply(self, table: RideTable, cache: RideCache | None = None) -> FloatArray:
        """Reconstructed target over the ride's grid, shape (n,) (gaps bridged linearly);
        ``cache``: the ride's, shared with the other targets (their common features once),
        or a window of it (:meth:`margin`)."""
        cache = cache or RideCache(table)
        shared = cache.memo.take(("product", id(self)))  # made by share_products, if it ran
        if shared is not None and shared[0] is self:  # stored with it: its id is not reused
            return np.asarray(shared[1])
        return combine(ride_blocks(cache, self.spec), [self])[0]

    def describe(self) -> str:
        """Lags, ridge, channels and feature kinds in one line."""
        return (
            f"lags=±{self.spec.lags}, ridge={self.ridge:g}, {len(self.spec.channels)} channels, "
            f"features {'+'.join(self.spec.kinds)}"
        )

    def apply_channels(
        self, channels: Mapping[str, ArrayLike], speed: ArrayLike, *, fs: float
    ) -> FloatArray:
        """Reconstructed target from the channels' arrays and the speed, shape (n,).

        Memory stays (n, 2L+1): the base features are weighted once per lag, then shifted and
        summed — the same numbers as :meth:`apply_features` of the full lagged matrix, which
        would hold (n, channels × kinds × (2L+1)) (≈ 13 GB for an hour of 18 channels).
        """
        return combine(feature_blocks(channels, speed, self.spec, fs=fs), [self])[0]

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


def combine(blocks: Sequence[FloatArray], inverses: Sequence[MisoInverse]) -> list[FloatArray]:
    """Each inverse's output from the base feature ``blocks`` of their common spec.

    The lagged features are never built. A row chunk of the blocks, with ``lags`` rows of
    context either side (zeros past the ride's ends), is put side by side once for every
    inverse and weighted once per lag (one matrix product, the inverses' weights stacked):
    ``z[r, j·(2L+1) + i]`` is lag ``i``'s term of inverse ``j`` from feature row ``r``. Output
    row ``s`` of the chunk sums ``z[s + i, j·(2L+1) + i]`` over ``i``: a diagonal of ``z``, read
    as a strided view. Inverses with long lags go a few per pass (at most :data:`_WIDTH`
    product columns), so the products of a chunk stay small.
    """
    spec = inverses[0].spec
    if any(inv.spec != spec for inv in inverses):
        raise InputError("inverses combined in one pass must share their feature spec")
    n, k, lags = blocks[0].shape[0], spec.base_width, spec.lags
    n_lags = 2 * lags + 1
    per_pass = max(1, _WIDTH // n_lags)  # long lags: fewer inverses per product
    if len(inverses) > per_pass:
        return [
            out
            for a in range(0, len(inverses), per_pass)
            for out in combine(blocks, inverses[a : a + per_pass])
        ]
    weights = np.concatenate(
        [(inv.coef / inv.scale).reshape(n_lags, k).T for inv in inverses], axis=1
    )
    # row chunks small enough for the features and their products to stay in cache, and
    # long enough that the 2L rows of context each carries add at most a quarter
    rows = int(min(_ROWS, max(_PRODUCTS // (k + weights.shape[1]), 8 * lags, 64)))
    padded = np.empty((min(n, rows) + 2 * lags, k))
    outs = [np.empty(n) for _ in inverses]
    for start in range(0, n, rows):
        stop = min(n, start + rows)
        lo, hi = max(0, start - lags), min(n, stop + lags)
        feats = padded[: stop - start + 2 * lags]  # feature rows start - lags … stop + lags
        head = lo - (start - lags)
        feats[:head] = 0.0
        np.concatenate([b[lo:hi] for b in blocks], axis=1, out=feats[head : head + hi - lo])
        feats[head + hi - lo :] = 0.0
        z = feats @ weights
        row, col = z.strides
        for j, (inv, u) in enumerate(zip(inverses, outs, strict=True)):
            terms = as_strided(
                z[:, j * n_lags :], (stop - start, n_lags), (row, row + col), writeable=False
            )
            np.sum(terms, axis=1, out=u[start:stop])
            u[start:stop] += inv.offset
    return outs


def share_products(cache: RideCache, inverses: Iterable[object]) -> None:
    """Compute, in one pass per feature spec, the outputs of every :class:`MisoInverse` among
    ``inverses`` and their blends' members that shares its spec with another, and leave them
    in ``cache`` for their :meth:`MisoInverse.apply` (which takes its own, once)."""
    groups: dict[FeatureSpec, dict[int, MisoInverse]] = {}
    todo = list(inverses)
    while todo:
        inv = todo.pop()
        if isinstance(inv, MisoInverse):
            groups.setdefault(inv.spec, {})[id(inv)] = inv
        else:
            todo.extend(getattr(inv, "members", ()))
    for spec, group in groups.items():
        if len(group) > 1:
            members = list(group.values())
            for inv, out in zip(members, combine(ride_blocks(cache, spec), members), strict=True):
                cache.memo.put(("product", id(inv)), (inv, out))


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
    rides: Iterable[tuple[FloatArray | LaggedFeatures, Mapping[str, ArrayLike]]],
    spec: FeatureSpec,
) -> NormalEquations:
    """Accumulate the normal equations in one pass, ride by ride (one ride in memory at a time).

    Parameters
    ----------
    rides
        ``(feature matrix or LaggedFeatures, {target name: (n_ride,) input})`` per
        identification ride (lagged features: summed by row windows,
        :func:`~axlebox.process.crossval.ride_stats`); every ride names the same targets. The
        raw sums are accumulated and standardised at the end (``Φₙ = Φ·D⁻¹``, ``D = diag(σ)``:
        ``ΦₙᵀΦₙ = D⁻¹ΦᵀΦD⁻¹``).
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
        everywhere = np.ones(f.shape[0], bool)
        st = ride_stats(
            f, {name: (np.asarray(u, dtype=np.float64), everywhere) for name, u in targets.items()}
        )
        gram += st.gram
        s1 += st.s1
        s2 += st.s2
        n_total += st.n
        for name in targets:
            rhs[name] = rhs.get(name, np.zeros(p)) + st.rhs[name]
            sums[name] = sums.get(name, 0.0) + st.usum[name]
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
        ((lagged_features(ch, v, spec, fs=fs), {target: u}) for ch, v, u in rides), spec
    )
    return ne.solve(target, ridge)

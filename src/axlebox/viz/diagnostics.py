"""Model diagnostics as data: Bode, pole–zero map, residual whiteness, pole stability, text.

Pure functions over a loaded model file (and a ride to test it on). The viz stage only draws
what :func:`diagnose_target` returns; the numbers come from :mod:`axlebox.process.sysid` and
:mod:`axlebox.process.invert`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from axlebox.errors import AxleboxError
from axlebox.ingest import RideTable
from axlebox.process.invert import Inverse
from axlebox.process.modelfile import ModelFile
from axlebox.process.siso import SisoInverse
from axlebox.process.sysid import PolyModel, arx, resid, stability_diagram
from axlebox.process.tables import filled
from axlebox.process.targets import Target, target_highpass
from axlebox.signals import is_irregularity
from axlebox.viz.series import parse_signal

__all__ = [
    "Bode",
    "PoleZero",
    "Residuals",
    "Stability",
    "TargetDiagnostics",
    "bode",
    "diagnose_model",
    "diagnose_target",
    "model_summary",
    "pole_zero",
    "target_entity",
]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

#: At most this many samples of a ride feed the residual test and the stability diagram.
MAX_DIAGNOSTIC_SAMPLES = 30_000
#: Model orders of the pole-stability diagram (ARX na = nb = n).
STABILITY_ORDERS = range(2, 21, 2)
#: At most this many samples feed each ARX fit of the stability diagram (fits cost N·n²).
MAX_STABILITY_SAMPLES = 3_000


@dataclass(frozen=True)
class Bode:
    """Frequency responses in dB and degrees (phase unwrapped) on one grid.

    ``model`` is ``G = B/(A·F)``, ``inverse`` the stabilised inverse ``G*`` (preview
    included), ``loop`` their product ``G·G*`` (0 dB, 0° where the inversion is exact).
    """

    frequency: FloatArray
    magnitude_db: dict[str, FloatArray]
    phase_deg: dict[str, FloatArray]


@dataclass(frozen=True)
class PoleZero:
    """Poles and zeros in z of the model and of its inverse.

    ``handled`` are the model's unstable (or on-circle) zeros the inversion dealt with
    (reflected for ``reflect``); ``reflected`` their images ``1/z̄`` (``reflect`` only).
    """

    poles: ComplexArray
    zeros: ComplexArray
    handled: ComplexArray
    reflected: ComplexArray
    inverse_poles: ComplexArray


@dataclass(frozen=True)
class Residuals:
    """Residual autocorrelation ``r_ee(τ)/r_ee(0)`` and its band ``±bound``."""

    lags: NDArray[np.int64]
    autocorr: FloatArray
    bound: float
    confidence: float
    white: bool
    samples: int


@dataclass(frozen=True)
class Stability:
    """Pole-stability diagram: natural frequency (Hz) of each pole per ARX order."""

    order: NDArray[np.int64]
    frequency_hz: FloatArray
    zeta: FloatArray
    stable: NDArray[np.bool_]


@dataclass(frozen=True)
class TargetDiagnostics:
    """Everything drawn for one target; the data-driven parts are ``None`` when absent."""

    entity: str
    name: str
    method: str
    text: str
    bode: Bode | None = None
    pole_zero: PoleZero | None = None
    residuals: Residuals | None = None
    stability: Stability | None = None


def target_entity(name: str) -> str:
    """Entity path of a target's diagnostics, e.g. ``/model/force/ws1_left/z``."""
    s = parse_signal(name)
    return "/model/" + "/".join(p for p in (s.group, s.place, s.axis) if p)


def bode(model: PolyModel, inverse: Inverse, *, n: int = 512) -> Bode:
    """Bode data of the model, its inverse and their product, ``n`` points in (0, fs/2]."""
    fs = 1.0 / model.Ts
    f = np.linspace(fs / (2.0 * n), fs / 2.0, n)
    w = 2.0 * np.pi * f
    g = model.frequency_response(w).G[0]
    gi = inverse.frequency_response(w)
    tiny = np.finfo(np.float64).tiny
    mag: dict[str, FloatArray] = {}
    ph: dict[str, FloatArray] = {}
    for key, h in (("model", g), ("inverse", gi), ("loop", g * gi)):
        mag[key] = 20.0 * np.log10(np.maximum(np.abs(h), tiny))
        ph[key] = np.degrees(np.unwrap(np.angle(h)))
    return Bode(frequency=f, magnitude_db=mag, phase_deg=ph)


def pole_zero(model: PolyModel, inverse: Inverse) -> PoleZero:
    """Poles and zeros of the model and its inverse (see :class:`PoleZero`)."""
    handled = np.asarray(inverse.handled, dtype=np.complex128)
    reflected = (
        1.0 / np.conj(handled) if inverse.method == "reflect" else np.zeros(0, np.complex128)
    )
    return PoleZero(
        poles=np.asarray(model.poles("io"), dtype=np.complex128),
        zeros=np.asarray(model.zeros(), dtype=np.complex128),
        handled=handled,
        reflected=np.asarray(reflected, dtype=np.complex128),
        inverse_poles=np.asarray(inverse.poles, dtype=np.complex128),
    )


def _data(
    target: Target, siso: SisoInverse, table: RideTable
) -> tuple[FloatArray, FloatArray] | None:
    """(y, u) of a SISO target on a ride, prepared as for the fit (mean removed)."""
    if siso.output not in table.signals or target.name not in table.signals:
        return None
    try:
        y, _ = filled(table, siso.output)
        u, _ = filled(table, target.name)
    except AxleboxError:
        return None
    n = min(y.size, MAX_DIAGNOSTIC_SAMPLES)
    y, u = y[:n] - y[:n].mean(), u[:n]
    if is_irregularity(target.name) and target.highpass_hz:
        u = target_highpass(u, fs=table.rate_hz, highpass_hz=target.highpass_hz)
    return y, u - u.mean()


def _residuals(model: PolyModel, y: FloatArray, u: FloatArray) -> Residuals | None:
    try:
        r = resid(model, y, u, max_lag=min(50, y.size - 1))
    except (AxleboxError, np.linalg.LinAlgError):
        return None
    return Residuals(r.lags, r.autocorr, r.bound, r.confidence, r.white, int(y.size))


def _stability(model: PolyModel, y: FloatArray, u: FloatArray) -> Stability | None:
    nk = model.delays[0]
    y, u = y[:MAX_STABILITY_SAMPLES], u[:MAX_STABILITY_SAMPLES]
    models, orders = [], []
    for n in STABILITY_ORDERS:
        if 4 * (2 * n) >= y.size:
            break
        try:
            models.append(arx(y, u, n, n, nk, Ts=model.Ts))
        except (AxleboxError, np.linalg.LinAlgError):
            continue
        orders.append(n)
    if not models:
        return None
    d = stability_diagram(models, orders=orders, which="io")
    return Stability(d.order, d.frequency_hz, d.zeta, d.stable)


def _fmt(x: Any) -> str:
    if isinstance(x, float):
        return f"{x:.4g}"
    if isinstance(x, complex):
        return f"{x.real:.4g}{x.imag:+.4g}j"
    return str(x)


def _target_text(target: Target, residuals: Residuals | None) -> str:
    lines = [f"## {target.name}", "", f"- method: **{target.method}**"]
    siso = target.inverse if isinstance(target.inverse, SisoInverse) else None
    if siso is not None:
        model = siso.model
        orders = " ".join(f"{k}={v}" for k, v in model.orders.items())
        lines += [
            f"- structure: **{model.structure}**, orders {orders}, Ts = {model.Ts:g} s",
            f"- output (what the model sees): `{siso.output}`",
            f"- noise variance: {_fmt(model.noise_variance)}",
        ]
        if model.report is not None:
            rep = model.report
            lines.append(
                f"- estimation: fit {rep.fit:.1f} %, FPE {_fmt(rep.fpe)}, AIC {_fmt(rep.aic)}, "
                f"BIC {_fmt(rep.bic)}, N = {rep.n_samples}, d = {rep.n_params}"
            )
    if siso is not None:
        inv = siso.filter
        handled = ", ".join(_fmt(complex(z)) for z in inv.handled) or "none"
        lines += [
            f"- inverse: **{inv.method}**, preview {inv.preview} samples, Td = {inv.td:g}, "
            f"high-pass {_fmt(inv.highpass_hz) if inv.highpass_hz else 'none'} Hz, "
            f"stable: {inv.stable}, causal: {inv.causal}",
            f"- zeros handled ({inv.method}): {handled}",
        ]
    if target.highpass_hz:
        lines.append(f"- target high-pass: {target.highpass_hz:g} Hz")
    if residuals is not None:
        verdict = "white" if residuals.white else "NOT white"
        lines.append(
            f"- residuals on this ride ({residuals.samples} samples): {verdict} at "
            f"{100 * residuals.confidence:g} % (bound ±{residuals.bound:.3g})"
        )
    if target.validation:
        lines.append(f"- validation: `{json.dumps(dict(target.validation), default=str)}`")
    return "\n".join(lines)


def diagnose_target(target: Target, table: RideTable | None = None) -> TargetDiagnostics:
    """The diagnostics of one target; SISO targets get plots, the others text only.

    Parameters
    ----------
    target : Target
        From :func:`axlebox.process.modelfile.load_model`.
    table : RideTable, optional
        A ride holding the target's input and output: residual autocorrelation and the
        pole-stability diagram are computed on it (at most
        :data:`MAX_DIAGNOSTIC_SAMPLES` samples).
    """
    entity = target_entity(target.name)
    siso = target.inverse
    if not isinstance(siso, SisoInverse):  # the plots are of a polynomial model and its inverse
        return TargetDiagnostics(entity, target.name, target.method, _target_text(target, None))
    model, inv = siso.model, siso.filter
    data = _data(target, siso, table) if table is not None else None
    residuals = _residuals(model, *data) if data is not None else None
    stability = _stability(model, *data) if data is not None else None
    return TargetDiagnostics(
        entity=entity,
        name=target.name,
        method=target.method,
        text=_target_text(target, residuals),
        bode=bode(model, inv),
        pole_zero=pole_zero(model, inv),
        residuals=residuals,
        stability=stability,
    )


def model_summary(model: ModelFile) -> str:
    """The model file as Markdown: rides, targets with method and validation, candidates."""
    lines = [
        "# Model",
        "",
        f"- sample rate {model.rate_hz:g} Hz, software {model.software_version or '?'}",
        f"- sha256 `{model.sha256 or '?'}`",
        f"- identified on: {', '.join(model.identification_rides) or '?'}",
        f"- validated on: {', '.join(model.validation_rides) or '?'}",
        "",
        "| target | method | structure | validation Pearson |",
        "|---|---|---|---|",
    ]
    for t in model.targets:
        p = t.validation.get("pearson")
        score = f"{100 * float(p):.1f} %" if isinstance(p, (int, float)) else "?"
        lines.append(f"| {t.name} | {t.method} | {t.validation.get('structure') or ''} | {score} |")
    if model.candidates:
        lines += ["", "## Candidates", "", "| target | method | description | Pearson |"]
        lines.append("|---|---|---|---|")
        for c in model.candidates:
            lines.append(f"| {c.target} | {c.method} | {c.description} | {c.pearson:.3f} |")
    return "\n".join(lines)


def diagnose_model(
    model: ModelFile, table: RideTable | None = None
) -> tuple[TargetDiagnostics, ...]:
    """:func:`diagnose_target` for every target of a model file."""
    return tuple(diagnose_target(t, table) for t in model.targets)

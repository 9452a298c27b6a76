"""Track irregularities synthesised from standard power spectral densities.

All PSDs here are one-sided in the angular spatial frequency Ω (rad/m): the variance of a
profile is ∫₀^∞ S(Ω) dΩ, in m². Profiles are sums of cosines with seeded random phases (an
inverse FFT), band-limited to a wavelength range.

FRA classes 1–6 (the form used throughout vehicle-dynamics literature, e.g. Garg & Dukkipati,
*Dynamics of Railway Vehicle Systems*, 1984), A in cm²·rad/m, k = 0.25::

    vertical   S_v(Ω) = k·A_v·Ω_c² / (Ω²·(Ω² + Ω_c²))
    alignment  S_a(Ω) = k·A_a·Ω_c² / (Ω²·(Ω² + Ω_c²))
    cross-level (height difference between the rails)
               S_h(Ω) = 4·k·A_v·Ω_c² / ((Ω² + Ω_c²)·(Ω² + Ω_s²))

ORE B176 (German low/high disturbance), A in m·rad::

    vertical   S_v(Ω) = A_v·Ω_c² / ((Ω² + Ω_r²)·(Ω² + Ω_c²))
    alignment  S_a(Ω) = A_a·Ω_c² / ((Ω² + Ω_r²)·(Ω² + Ω_c²))
    cross-level angle S_φ(Ω) = (A_v/b²)·Ω_c²·Ω² / ((Ω² + Ω_r²)(Ω² + Ω_c²)(Ω² + Ω_s²)),
               height difference S_h = 4b²·S_φ (b = half the contact base, 0.75 m)

The left and right rails are ``z ± h/2`` (correlated through the common vertical profile ``z``,
different through the cross-level ``h``); both share the alignment.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from axlebox.errors import InputError

__all__ = [
    "TRACK_CLASSES",
    "TrackClass",
    "TrackProfile",
    "band_rms",
    "route_id_of",
    "synthesise_track",
]

FloatArray = NDArray[np.floating[Any]]


@dataclass(frozen=True)
class TrackClass:
    """Coefficients of one track-quality class; ``family`` is ``"fra"`` or ``"ore"``."""

    name: str
    family: str
    a_v: float  # m²·rad/m (FRA, after cm² → m²) or m·rad (ORE)
    a_a: float
    omega_c: float  # rad/m
    omega_s: float  # rad/m
    omega_r: float = 0.0  # rad/m (ORE only)

    def psd(self, omega: FloatArray, kind: str, *, half_base: float = 0.75) -> FloatArray:
        """One-sided PSD (m²/(rad/m)) of ``kind`` = vertical, alignment or crosslevel."""
        w2 = np.asarray(omega, dtype=float) ** 2
        wc2, ws2 = self.omega_c**2, self.omega_s**2
        with np.errstate(divide="ignore", invalid="ignore"):
            if self.family == "fra":
                k = 0.25
                table = {
                    "vertical": k * self.a_v * wc2 / (w2 * (w2 + wc2)),
                    "alignment": k * self.a_a * wc2 / (w2 * (w2 + wc2)),
                    "crosslevel": 4 * k * self.a_v * wc2 / ((w2 + wc2) * (w2 + ws2)),
                }
            else:
                wr2 = self.omega_r**2
                angle = (
                    (self.a_v / half_base**2) * wc2 * w2 / ((w2 + wr2) * (w2 + wc2) * (w2 + ws2))
                )
                table = {
                    "vertical": self.a_v * wc2 / ((w2 + wr2) * (w2 + wc2)),
                    "alignment": self.a_a * wc2 / ((w2 + wr2) * (w2 + wc2)),
                    "crosslevel": 4 * half_base**2 * angle,
                }
        if kind not in table:
            raise InputError(f"PSD kind must be one of {sorted(table)}, got {kind!r}")
        return np.where(w2 > 0, table[kind], 0.0)


_CM2 = 1e-4  # cm² → m²
TRACK_CLASSES: dict[str, TrackClass] = {
    f"fra{n}": TrackClass(f"fra{n}", "fra", av * _CM2, aa * _CM2, 0.8245, 0.8209)
    for n, av, aa in [
        (1, 1.2107, 3.3634),
        (2, 1.0181, 1.2107),
        (3, 0.6816, 0.4128),
        (4, 0.5376, 0.3027),
        (5, 0.2095, 0.0762),
        (6, 0.0339, 0.0339),
    ]
}
TRACK_CLASSES["ore-low"] = TrackClass("ore-low", "ore", 4.032e-7, 2.119e-7, 0.8246, 0.4380, 0.0206)
TRACK_CLASSES["ore-high"] = TrackClass(
    "ore-high", "ore", 1.080e-6, 6.125e-7, 0.8246, 0.4380, 0.0206
)


@dataclass(frozen=True)
class TrackProfile:
    """Rail geometry sampled every ``dx`` metres from ``x = 0``: left/right vertical, alignment."""

    dx: float
    left: FloatArray
    right: FloatArray
    alignment: FloatArray
    track_class: str
    wavelengths: tuple[float, float]

    @property
    def x(self) -> FloatArray:
        """Positions of the samples, m."""
        return np.arange(self.left.size) * self.dx

    def at(self, x: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Left, right and alignment at positions ``x`` (linear interpolation)."""
        grid = self.x
        return (
            np.interp(x, grid, self.left),
            np.interp(x, grid, self.right),
            np.interp(x, grid, self.alignment),
        )


def route_id_of(track: TrackProfile) -> str:
    """The route id the simulator gives a line: ``line-<8 hex digits>`` of its geometry.

    The digits are the start of the SHA-256 of the profile itself (sample spacing, both rails
    and the alignment), so rides over the same line get the same route id whatever stretch of
    it they run, and a different line (another track seed, class or length) another one.
    """
    h = hashlib.sha256(f"axlebox.track dx={track.dx!r} n={track.left.size}".encode())
    for profile in (track.left, track.right, track.alignment):
        h.update(np.ascontiguousarray(profile, dtype="<f8").tobytes())
    return f"line-{h.hexdigest()[:8]}"


def _synth(
    rng: np.random.Generator, n: int, dx: float, psd: FloatArray, band: tuple[float, float]
) -> FloatArray:
    """A profile of n samples whose one-sided PSD (per rad/m) is ``psd`` inside ``band``."""
    omega = 2 * np.pi * np.fft.rfftfreq(n, d=dx)
    d_omega = 2 * np.pi / (n * dx)
    keep = (omega >= band[0]) & (omega <= band[1])
    amp = np.sqrt(2.0 * psd * d_omega) * keep  # each cosine has variance amp²/2 = S·dΩ
    phase = rng.uniform(0.0, 2 * np.pi, size=omega.size)
    spectrum = amp * np.exp(1j * phase) * (n / 2.0)
    return np.fft.irfft(spectrum, n=n)


def synthesise_track(
    length: float,
    *,
    track_class: str = "ore-high",
    seed: int = 0,
    dx: float = 0.02,
    wavelengths: tuple[float, float] = (0.5, 150.0),
    half_base: float = 0.75,
) -> TrackProfile:
    """Random rail profiles of a standard class, reproducible from ``seed``.

    Parameters
    ----------
    length
        Track length to cover, m.
    track_class
        ``fra1`` … ``fra6`` or ``ore-low`` / ``ore-high`` (see :data:`TRACK_CLASSES`), or
        ``smooth`` for perfect track.
    dx
        Sample spacing, m; must resolve the shortest wavelength (≥ 4 samples).
    wavelengths
        Shortest and longest wavelength kept, m (the PSD is zero outside).

    Returns
    -------
    TrackProfile
    """
    lo, hi = wavelengths
    if not 0 < lo < hi:
        raise InputError(f"wavelengths must satisfy 0 < shortest < longest, got {wavelengths}")
    if dx <= 0 or dx > lo / 4:
        raise InputError(f"dx must be in (0, shortest wavelength / 4 = {lo / 4}], got {dx}")
    if length <= 0:
        raise InputError(f"length must be positive, got {length}")
    # A whole number of longest waves plus margin keeps the FFT grid fine enough at long waves.
    n = int(np.ceil(max(length, 2 * hi) / dx)) + 1
    if track_class == "smooth":
        zero = np.zeros(n)
        return TrackProfile(dx, zero, zero.copy(), zero.copy(), track_class, wavelengths)
    if track_class not in TRACK_CLASSES:
        raise InputError(
            f"unknown track class {track_class!r}; expected one of "
            f"{', '.join([*TRACK_CLASSES, 'smooth'])}"
        )
    tc = TRACK_CLASSES[track_class]
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x7A0C]))
    omega = 2 * np.pi * np.fft.rfftfreq(n, d=dx)
    band = (2 * np.pi / hi, 2 * np.pi / lo)
    vertical = _synth(rng, n, dx, tc.psd(omega, "vertical", half_base=half_base), band)
    cross = _synth(rng, n, dx, tc.psd(omega, "crosslevel", half_base=half_base), band)
    align = _synth(rng, n, dx, tc.psd(omega, "alignment", half_base=half_base), band)
    return TrackProfile(
        dx, vertical + cross / 2, vertical - cross / 2, align, track_class, wavelengths
    )


def band_rms(
    track_class: str,
    kind: str,
    wavelengths: tuple[float, float],
    *,
    half_base: float = 0.75,
    n: int = 20001,
) -> float:
    """RMS (m) of a class's ``kind`` profile between two wavelengths: √∫S dΩ over the band."""
    tc = TRACK_CLASSES[track_class]
    omega = np.linspace(2 * np.pi / wavelengths[1], 2 * np.pi / wavelengths[0], n)
    return float(np.sqrt(np.trapezoid(tc.psd(omega, kind, half_base=half_base), omega)))

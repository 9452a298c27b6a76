"""Instrumented wheelset: axle bending strain → bending moment → wheel–rail contact forces.

Sign conventions and statics (outboard journals, as on freight wagons), per side of the axle:

* two full bridges 90° apart at a cross-section read, with the axle rotation angle θ,
  ``ε_a = (M_v cos θ + M_h sin θ)/(E·W)`` and ``ε_b = (−M_v sin θ + M_h cos θ)/(E·W)``,
  so ``√(ε_a² + ε_b²)·E·W = √(M_v² + M_h²) ≈ M_v`` without knowing θ (M_h, from longitudinal
  creep forces, is a few per cent of M_v); W = π(d⁴ − dᵢ⁴)/(32 d) (solid: πd³/32);
* section 1 lies between journal and wheel, ``u₁`` from the journal: ``M₁ = P·u₁`` with P the
  journal (axle-box) load;
* section 2 lies inboard of the wheel: ``M₂ = P·d_w − r₀·Y_out`` where ``d_w`` is the journal-to-
  contact distance, r₀ the wheel radius and ``Y_out`` the lateral contact force pointing out of
  the track (left wheel: +y, right wheel: −y);
* the unsprung mass between journal and contact (half a wheelset) needs its inertia:
  ``Q = P + m_w·a_z`` with a_z the axle-box accelerometer's vertical reading (it includes g).

So ``[P, Y_out]ᵀ = C·[M₁, M₂]ᵀ`` with ``C = [[u₁, 0], [d_w, −r₀]]⁻¹``; a measured calibration
matrix may replace C.

Approximation: the axle's own mass is lumped with the wheel, so the inertia of the axle between
the wheel and section 2 is left out of ``M₂`` (the simulator makes the same assumption, so its
"measured" forces cannot show the error; on a real wheelset it is a few hundred N plus a part
proportional to a_z — calibrate with a rig matrix when it matters).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import signal

from axlebox.errors import InputError
from axlebox.vehicle import Vehicle

__all__ = ["WheelForces", "bending_moment", "calibration_matrix", "wheel_forces"]

FloatArray = NDArray[np.float64]


def _as_1d(name: str, x: Any) -> FloatArray:
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim != 1:
        raise InputError(f"{name} must have shape (n_samples,), got {arr.shape}")
    if arr.size == 0:
        raise InputError(f"{name} is empty")
    return arr


def bending_moment(
    strain_a: Any,
    strain_b: Any,
    *,
    youngs_modulus: float,
    section_modulus: float,
    remove_bias: bool = True,
) -> FloatArray:
    """Bending moment magnitude M = E·W·√(ε_a² + ε_b²) from two bridges 90° apart.

    Parameters
    ----------
    strain_a, strain_b
        Dimensionless strain of the two bridges, shape (n_samples,).
    remove_bias
        Subtract each bridge's mean first. The rotating moment averages to zero over whole
        revolutions, so the mean of a ride is the bridge's offset (zero drift, amplifier bias).

    Returns
    -------
    numpy.ndarray
        M in N·m, shape (n_samples,).
    """
    a, b = _as_1d("strain_a", strain_a), _as_1d("strain_b", strain_b)
    if a.shape != b.shape:
        raise InputError(
            f"strain_a and strain_b must have the same shape, got {a.shape} and {b.shape}"
        )
    if not (np.isfinite(a).all() and np.isfinite(b).all()):
        raise InputError("strain contains NaN or inf; fill or cut gaps before computing moments")
    if remove_bias:
        a, b = a - a.mean(), b - b.mean()
    return youngs_modulus * section_modulus * np.hypot(a, b)


def calibration_matrix(vehicle: Vehicle) -> FloatArray:
    """C with [P, Y_out]ᵀ = C·[M₁, M₂]ᵀ from the vehicle file's lever arms (see module doc)."""
    geo, axle = vehicle.geometry, vehicle.axle
    d_w = geo.journal_half_spacing - geo.contact_half_base
    k = np.array([[axle.section_outboard, 0.0], [d_w, -geo.wheel_radius]])
    return np.linalg.inv(k)


@dataclass(frozen=True)
class WheelForces:
    """Contact forces on one wheel, N, in the track frame (z up, y left)."""

    vertical: FloatArray  # Q
    lateral: FloatArray  # Y (+ = towards the left rail)
    journal: FloatArray  # P, the axle-box load


def wheel_forces(
    m_outboard: Any,
    m_inboard: Any,
    acc_z: Any,
    *,
    vehicle: Vehicle,
    side: str,
    calibration: Any = None,
    lowpass_hz: float | None = None,
    fs: float | None = None,
) -> WheelForces:
    """Vertical and lateral contact forces of one wheel of the instrumented wheelset.

    Parameters
    ----------
    m_outboard, m_inboard
        Bending moments (N·m) at the section between journal and wheel and inboard of the wheel.
    acc_z
        The axle box's vertical accelerometer reading, m/s² (including g), same length.
    side
        ``"left"`` or ``"right"`` (in running direction).
    calibration
        2×2 matrix C replacing :func:`calibration_matrix` (e.g. from a calibration rig).
    lowpass_hz, fs
        Optional zero-phase 4th-order Butterworth low-pass of the forces (EN 14363 evaluates
        wheel forces below 20 Hz), with the sample rate fs in Hz.
    """
    if side not in ("left", "right"):
        raise InputError(f"side must be 'left' or 'right', got {side!r}")
    m1, m2 = _as_1d("m_outboard", m_outboard), _as_1d("m_inboard", m_inboard)
    az = _as_1d("acc_z", acc_z)
    if not m1.shape == m2.shape == az.shape:
        raise InputError(
            f"moments and acceleration must have the same shape, got {m1.shape}, "
            f"{m2.shape} and {az.shape}"
        )
    c = calibration_matrix(vehicle) if calibration is None else np.asarray(calibration, float)
    if c.shape != (2, 2):
        raise InputError(f"calibration must have shape (2, 2), got {c.shape}")
    p, y_out = c @ np.vstack([m1, m2])
    q = p + 0.5 * vehicle.unsprung.wheelset_mass * az
    y = y_out if side == "left" else -y_out
    if lowpass_hz is not None:
        if fs is None or not 0 < lowpass_hz < fs / 2:
            raise InputError(
                f"lowpass_hz must lie in (0, fs/2) with fs given, got {lowpass_hz} and fs={fs}"
            )
        sos = signal.butter(4, lowpass_hz, fs=fs, output="sos")
        q, y, p = (signal.sosfiltfilt(sos, s) for s in (q, y, p))
    return WheelForces(vertical=q, lateral=y, journal=p)

"""Instrumented wheelset: axle bending strain → bending moment → wheel–rail contact forces.

Sign conventions and statics (outboard journals, as on freight wagons), per side of the axle:

* section 1 lies between journal and wheel, ``u₁`` from the journal: ``M₁ = P·u₁`` with P the
  journal (axle-box) load;
* section 2 lies inboard of the wheel: ``M₂ = P·d_w − r₀·Y_out`` where ``d_w`` is the journal-to-
  contact distance, r₀ the wheel radius and ``Y_out`` the lateral contact force pointing out of
  the track (left wheel: +y, right wheel: −y);
* the unsprung mass between journal and contact (half a wheelset) needs its inertia:
  ``Q = P + m_w·a_z`` with a_z the axle-box accelerometer's vertical reading (it includes g).

So ``[P, Y_out]ᵀ = C·[M₁, M₂]ᵀ`` with ``C = [[u₁, 0], [d_w, −r₀]]⁻¹``, the exact solution of the
2×2 linear system; a calibration rig's matrix may replace it (``[calibration]`` of the vehicle
file, :class:`axlebox.vehicle.Calibration`). The moments come from the strain, ``M = E·W·ε``
with W = π(d⁴ − dᵢ⁴)/(32 d) (solid: πd³/32), in one of two forms (:func:`strain_channels`):

``bend`` — ``ws1_<side>.bend.{1,2}``
    one de-rotated, **signed** bending strain per section (1 outboard, 2 inboard), as many
    wheelset DAQs deliver it: ``M = E·W·ε``, sign kept, used as delivered (zero the channels
    on the unloaded axle: an offset is a force). Exact whatever the sign of the moments.
``bridge`` — ``ws1_<side>.strain.{a1,b1,a2,b2}``
    two full bridges 90° apart per section rotating with the axle, which read, with the
    rotation angle θ, ``ε_a = (M_v cos θ + M_h sin θ)/(E·W)`` and
    ``ε_b = (−M_v sin θ + M_h cos θ)/(E·W)``, so ``√(ε_a² + ε_b²)·E·W = √(M_v² + M_h²)``
    without knowing θ — a **magnitude**: the sign of M_v is lost (and M_h, from longitudinal
    creep forces, adds ½(M_h/M_v)² relatively, ~10⁻³). Each bridge's mean over the ride is
    its offset and is removed.

**When the magnitude form is exact**: only while both moments keep one (positive) sign over
the ride. ``M₁ = P·u₁`` does while the wheel is loaded. ``M₂ = P·d_w − r₀·Y_out`` crosses zero
where the outward lateral force exceeds ``P·d_w/r₀`` (0.54·P on the built-in Fals: flange
contact, hard curving; sooner on axles whose journals sit close to the wheels); there
``|M₂|`` folds the negative part up and the forces it gives are wrong (a lateral force of the
wrong size, a vertical one with it). Log the signed ``bend`` form when that can happen.

A ride's strain channels of one side must form one complete set of one form: three of four
bridges, one section of two, or channels of both forms are refused (:func:`strain_channels`).

Approximation: the axle's own mass is lumped with the wheel, so the inertia of the axle between
the wheel and section 2 is left out of ``M₂`` (the simulator makes the same assumption, so its
"measured" forces cannot show the error; on a real wheelset it is a few hundred N plus a part
proportional to a_z — calibrate with a rig matrix when it matters).
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from axlebox.errors import DataError, InputError
from axlebox.process.invert import butter_sos, zero_phase
from axlebox.vehicle import Vehicle

__all__ = [
    "STRAIN_FORMS",
    "WheelForces",
    "bending_moment",
    "calibration_matrix",
    "forces_from_strain",
    "rig_matrix",
    "section_moment",
    "strain_channels",
    "strain_signals",
    "wheel_forces",
]

#: Strain forms and the signal suffixes of each, per side: ``ws1_<side>.<suffix>``.
STRAIN_FORMS: dict[str, tuple[str, ...]] = {
    "bridge": ("strain.a1", "strain.b1", "strain.a2", "strain.b2"),
    "bend": ("bend.1", "bend.2"),
}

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


def section_moment(bend: Any, *, youngs_modulus: float, section_modulus: float) -> FloatArray:
    """Signed bending moment M = E·W·ε of a de-rotated section strain (the ``bend`` form).

    Parameters
    ----------
    bend
        Dimensionless, signed bending strain of one section, shape (n_samples,). Used as
        given: no offset is removed (its mean is the static load, not a bias).

    Returns
    -------
    numpy.ndarray
        M in N·m, shape (n_samples,), with the sign of ``bend``.
    """
    e = _as_1d("bend", bend)
    if not np.isfinite(e).all():
        raise InputError("strain contains NaN or inf; fill or cut gaps before computing moments")
    return youngs_modulus * section_modulus * e


def strain_signals(side: str, form: str) -> list[str]:
    """The signal names of one side's strain in ``form`` (``bridge`` or ``bend``)."""
    if form not in STRAIN_FORMS:
        raise InputError(f"strain form must be one of {', '.join(STRAIN_FORMS)}, got {form!r}")
    return [f"ws1_{side}.{suffix}" for suffix in STRAIN_FORMS[form]]


def strain_channels(names: Collection[str], side: str, *, where: str) -> str | None:
    """Which strain form one side of the instrumented wheelset has: ``bridge``, ``bend`` or None.

    Parameters
    ----------
    names
        The ride's signal names.
    side
        ``"left"`` or ``"right"``.
    where
        What the names belong to, for the message (``"ride fals-01-3f9a2c-r000"``).

    Raises
    ------
    DataError
        The side has strain channels that do not form one complete set of one form (some
        bridges or one section missing, or channels of both forms); the message names the
        missing ones.
    """
    have = {form: [n for n in strain_signals(side, form) if n in names] for form in STRAIN_FORMS}
    present = [form for form, found in have.items() if found]
    if not present:
        return None
    if len(present) > 1:
        found = ", ".join(n for form in present for n in have[form])
        raise DataError(
            f"{where}: ws1_{side} has strain channels of both forms ({found}); map one "
            f"form only: the bridge pairs strain.{{a1,b1,a2,b2}} or the sections bend.{{1,2}}"
        )
    form = present[0]
    missing = [n for n in strain_signals(side, form) if n not in names]
    if missing:
        raise DataError(
            f"{where}: the ws1_{side} strain channels are incomplete ({form} form): missing "
            f"{', '.join(missing)}; have {', '.join(have[form])}"
        )
    return form


def rig_matrix(vehicle: Vehicle, side: str) -> FloatArray | None:
    """C with ``[P, Y_out]ᵀ = C·[M₁, M₂]ᵀ`` from the vehicle file's calibration-rig matrix of
    ``ws1_<side>`` (None when the file gives none).

    The rig's K maps strains to ``[P, Y]`` (Y + to the left); so ``C = diag(1, ±1)·K/(E·W)``,
    + on the left wheel, − on the right (``Y_out = ∓Y``).
    """
    k = getattr(vehicle.calibration, f"ws1_{side}", None)
    if k is None:
        return None
    ew = vehicle.axle.youngs_modulus * vehicle.axle.section_modulus
    flip = np.diag([1.0, 1.0 if side == "left" else -1.0])
    return np.asarray(flip @ np.asarray(k, dtype=np.float64) / ew)


def forces_from_strain(
    strain: Sequence[Any],
    acc_z: Any,
    *,
    form: str,
    vehicle: Vehicle,
    side: str,
    lowpass_hz: float | None = None,
    fs: float | None = None,
) -> WheelForces:
    """Contact forces of one wheel of the instrumented wheelset from its strain channels.

    Parameters
    ----------
    strain
        The side's strain signals in the order of :func:`strain_signals`: a1, b1, a2, b2
        (``form="bridge"``) or bend.1, bend.2 (``form="bend"``), dimensionless.
    acc_z
        The axle box's vertical accelerometer reading, m/s² (including g).
    form
        ``"bridge"`` (moment magnitudes, :func:`bending_moment`) or ``"bend"`` (signed
        moments, :func:`section_moment`); see the module docstring for when they agree.
    vehicle, side, lowpass_hz, fs
        As in :func:`wheel_forces`; the vehicle file's calibration-rig matrix of the wheel,
        when it has one, replaces the lever arms (:func:`rig_matrix`).
    """
    names = strain_signals(side, form)
    if len(strain) != len(names):
        raise InputError(
            f"the {form} form needs {len(names)} strain signals ({', '.join(names)}), "
            f"got {len(strain)}"
        )
    e, w = vehicle.axle.youngs_modulus, vehicle.axle.section_modulus
    if form == "bridge":
        m1 = bending_moment(strain[0], strain[1], youngs_modulus=e, section_modulus=w)
        m2 = bending_moment(strain[2], strain[3], youngs_modulus=e, section_modulus=w)
    else:
        m1, m2 = (section_moment(x, youngs_modulus=e, section_modulus=w) for x in strain)
    return wheel_forces(
        m1,
        m2,
        acc_z,
        vehicle=vehicle,
        side=side,
        calibration=rig_matrix(vehicle, side),
        lowpass_hz=lowpass_hz,
        fs=fs,
    )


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
        2×2 matrix C replacing :func:`calibration_matrix` (e.g. from a calibration rig, as
        :func:`rig_matrix` makes it from the vehicle file).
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
    if not np.isfinite(c).all():
        raise InputError("calibration must hold finite numbers")
    p, y_out = c @ np.vstack([m1, m2])
    q = p + 0.5 * vehicle.unsprung.wheelset_mass * az
    y = y_out if side == "left" else -y_out
    if lowpass_hz is not None:
        if fs is None or not 0 < lowpass_hz < fs / 2:
            raise InputError(
                f"lowpass_hz must lie in (0, fs/2) with fs given, got {lowpass_hz} and fs={fs}"
            )
        sos = butter_sos(4, lowpass_hz, "lowpass", fs)
        q, y, p = (zero_phase(sos, s) for s in (q, y, p))
    return WheelForces(vertical=q, lateral=y, journal=p)

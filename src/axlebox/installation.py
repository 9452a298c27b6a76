"""Calibration errors of one installation of a triaxial accelerometer.

An accelerometer mounted on a vehicle reads ``a_meas = M @ a_true`` with M = S·C·R: R its
mounting misalignment (a small rotation), C its cross-axis sensitivity (I + off-diagonal
terms), S its scale (diag(1 + s)); a gyro mounted with it reads ``R @ ω``. The simulator draws
one installation per vehicle (:func:`axlebox.sim.sensors.draw_sensor_errors`); the fit reads its
held-out rides through other installations to calibrate the band for a re-installed sensor set
(:mod:`axlebox.process.reinstall`). Both build M here, from the same 12 unit normal draws.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["DRAWS", "installation_matrix", "rotation"]

#: Unit normal draws per accelerometer: 3 scale, 6 cross-axis, 3 rotation-vector components
DRAWS = 12


def rotation(theta: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rotation matrix of the rotation vector ``theta`` (Rodrigues' formula)."""
    angle = float(np.linalg.norm(theta))
    if angle == 0.0:
        return np.eye(3)
    k = theta / angle
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * kx + (1.0 - np.cos(angle)) * (kx @ kx)


def installation_matrix(
    z: NDArray[np.float64], *, scale: float, cross_axis: float, misalignment: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(M, R)`` of one accelerometer from :data:`DRAWS` unit normals ``z``: scale errors
    ``scale·z[0:3]``, cross-axis terms ``cross_axis·z[3:9]``, rotation vector
    ``misalignment·z[9:12]`` (rad); M = diag(1 + s) · (I + X) · R."""
    off = ~np.eye(3, dtype=bool)
    s = np.diag(1.0 + scale * z[0:3])
    c = np.eye(3)
    c[off] = cross_axis * z[3:9]
    r = rotation(misalignment * z[9:12])
    return s @ c @ r, r

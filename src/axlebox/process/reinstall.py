"""A ride as another installation of its accelerometers would have recorded it.

The fit's held-out rides are read through such re-installations to calibrate the band
(:func:`axlebox.process.fit.fit_targets`): a model fitted and cross-validated on one
installation sees its own sensors' scale, cross-axis and mounting errors in every ride, so the
held-out errors say nothing of what a re-mounted sensor set does to the reconstruction — on
the mismatch protocol's "sensors re-installed" rides that band held 80–92 % of the alignment
and vertical irregularity instead of 95 %.

Each accelerometer triple ``<place>.acc.{x,y,z}`` of the ride is multiplied by a drawn
M = diag(1 + s)·(I + X)·R (:func:`axlebox.installation.installation_matrix`) and a gyro
triple at the same place by R — on the samples where all three axes are valid (elsewhere the
values stay as they were, so validity is unchanged). The errors are drawn *on top of* the
ride's own installation, which the fit has absorbed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from axlebox.errors import InputError
from axlebox.ingest import RideTable
from axlebox.installation import DRAWS, installation_matrix
from axlebox.process.tables import with_signals

__all__ = ["SensorTolerance", "reinstalled"]


@dataclass(frozen=True)
class SensorTolerance:
    """How far another installation of the accelerometers may read from this one: standard
    deviations of each axis's relative scale error, of each cross-axis sensitivity and of the
    mounting rotation about each axis (rad); ``draws`` re-installations per held-out ride.

    The defaults (2 %, 1 %, 0.01 rad ≈ 0.6°) are an assumption of this tool, typical of a
    MEMS accelerometer's data sheet (sensitivity and cross-axis tolerances) and of a sensor
    bolted to an axle-box bracket by hand; set them from your sensors' data sheets and your
    mounting practice, or all to 0 for a band valid only for the installation that recorded
    the identification rides.
    """

    scale: float = 0.02
    cross_axis: float = 0.01
    misalignment: float = 0.01
    draws: int = 4

    def __post_init__(self) -> None:
        for name in ("scale", "cross_axis", "misalignment"):
            v = getattr(self, name)
            if not 0.0 <= v <= 0.2:
                raise InputError(f"sensor tolerance {name} must be within 0..0.2, got {v}")
        if not 1 <= self.draws <= 100:
            raise InputError(f"sensor tolerance draws must be 1 to 100, got {self.draws}")

    @property
    def off(self) -> bool:
        """No re-installation error at all: the held-out rides are read as recorded."""
        return self.scale == self.cross_axis == self.misalignment == 0.0

    def to_dict(self) -> dict[str, float | int]:
        """Plain JSON numbers (the model file's ``uncertainty.sensor_tolerance``)."""
        return {
            "scale": self.scale,
            "cross_axis": self.cross_axis,
            "misalignment_rad": self.misalignment,
            "draws": self.draws,
        }


def reinstalled(
    table: RideTable, tolerance: SensorTolerance, rng: np.random.Generator
) -> RideTable:
    """The ride as one random re-installation within ``tolerance`` reads it (places in sorted
    order, :data:`~axlebox.installation.DRAWS` normals each, so one ``rng`` seed gives one
    installation)."""
    # measured places only (``truth.`` and ``recon.`` columns keep their values)
    places = sorted({n.split(".")[0] for n in table.signals if n.count(".") == 2 and ".acc." in n})
    extra = {}
    for place in places:
        m, r = installation_matrix(
            rng.standard_normal(DRAWS),
            scale=tolerance.scale,
            cross_axis=tolerance.cross_axis,
            misalignment=tolerance.misalignment,
        )
        for quantity, matrix in (("acc", m), ("gyro", r)):
            names = [f"{place}.{quantity}.{ax}" for ax in "xyz"]
            if not all(n in table.signals for n in names):
                continue
            x = np.stack([np.asarray(table.signals[n], dtype=np.float64) for n in names], axis=1)
            ok = np.logical_and.reduce([np.asarray(table.valid[n], dtype=bool) for n in names])
            y = np.where(ok[:, None], x @ matrix.T, x)
            for i, n in enumerate(names):
                extra[n] = (y[:, i], np.asarray(table.valid[n], dtype=bool), table.units[n])
    return with_signals(table, extra)

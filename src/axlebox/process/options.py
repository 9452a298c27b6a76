"""The search space of ``axlebox fit``: :class:`FitOptions`, checked whole on creation."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from axlebox.errors import InputError
from axlebox.process.crossval import RIDGE_PATH
from axlebox.process.fit_siso import STRUCTURES
from axlebox.process.invert import METHODS as INVERT_METHODS
from axlebox.process.methods import DEFAULT_METHODS, METHODS
from axlebox.process.miso import ALL_FEATURES, CORNER_FEATURES, FEATURES
from axlebox.process.reinstall import SensorTolerance

__all__ = ["NARX_KINDS", "FitOptions"]

#: The ``narx`` candidates' feature sets: the ``miso`` kinds with the corner kinds
NARX_KINDS = (
    (*FEATURES, "rel_vel", "rel_disp", "friction", "friction_disp"),
    (*FEATURES, *CORNER_FEATURES),
)


@dataclass(frozen=True)
class FitOptions:
    """Search space of :func:`fit_targets` (keyword-only everywhere); checked on creation.

    ``lags`` × ``kinds`` are the ``miso`` candidates, ``fir_lags`` the longest ``fir`` one
    (half of it is tried too), ``narx_lags`` × ``narx_kinds`` the ``narx`` ones (with
    ``friction_widths`` and ``stages`` of :class:`~axlebox.process.miso.FeatureSpec`, the lever
    arms from ``vehicle``, default the vehicle the first ride names); ``ridges`` is the
    regularisation path every candidate is cross-validated along; ``folds`` the most folds
    (leave-one-ride-out up to that many rides); ``blend``: also try each target's two best
    methods' weighted means (:mod:`~axlebox.process.blend`) and keep one where it scores best;
    ``sensor_tolerance`` the re-installations of the accelerometers the band is calibrated for
    (:class:`~axlebox.process.reinstall.SensorTolerance`).

    ``highpass_hz`` is the corner of the integrators' zero-phase high-pass (and of the
    irregularity references): irregularity targets are fitted at it. A contact force carries
    content below it (lateral guidance on long waves, load transfer) that the integrals can
    follow further down, so force targets are fitted at each corner of ``force_highpass_hz``
    and keep, per method, the one whose reported cross-validated score (against the raw
    reference, the same for every corner) is best. ``highpass_hz`` alone does not move the
    forces' corners: set ``force_highpass_hz`` too (``(c,)`` for one corner ``c``).
    """

    methods: tuple[str, ...] = DEFAULT_METHODS
    lags: tuple[int, ...] = (5, 10)
    kinds: tuple[tuple[str, ...], ...] = (("acc", "vel", "disp", "vel_v"),)
    ridges: tuple[float, ...] = RIDGE_PATH
    fir_lags: int = 40
    narx_lags: tuple[int, ...] = (3, 5)
    narx_kinds: tuple[tuple[str, ...], ...] = NARX_KINDS
    friction_widths: tuple[float, ...] = (0.001, 0.003, 0.01)
    stages: tuple[float, ...] = (0.005, 0.01, 0.015)
    vehicle: Any = field(default=None, compare=False)
    highpass_hz: float = 0.3
    force_highpass_hz: tuple[float, ...] = (0.3, 0.2)
    structures: tuple[str, ...] = ("arx", "oe")
    max_order: int = 10
    max_delay: int = 2
    invert_method: str = "reflect"
    folds: int = 5
    blend: bool = True
    sensor_tolerance: SensorTolerance = field(default_factory=SensorTolerance)

    def __post_init__(self) -> None:
        def among(name: str, values: Sequence[str], valid: Sequence[str]) -> None:
            bad = [v for v in values if v not in valid]
            if bad or not values:
                raise InputError(
                    f"{name} must be among {', '.join(valid)}, got {list(values) or 'none'}"
                )

        among("methods", self.methods, tuple(METHODS))
        among("structures", self.structures, STRUCTURES)
        among("invert_method", (self.invert_method,), sorted(INVERT_METHODS))
        for kinds in self.kinds:
            among("feature kinds", kinds, FEATURES)
        for kinds in self.narx_kinds:
            among("narx feature kinds", kinds, ALL_FEATURES)
        if not self.kinds or not self.narx_kinds:
            raise InputError("kinds and narx_kinds must name at least one feature set each")
        for name, lags in (("lags", self.lags), ("narx_lags", self.narx_lags)):
            if not lags or any(not 0 <= lag <= 200 for lag in lags):
                raise InputError(f"{name} must be 0 to 200, got {list(lags)}")
        for name, values, low in (
            ("friction_widths", self.friction_widths, 1e-6),
            ("stages", self.stages, 0.0),
        ):
            if not values or any(not low <= v <= 1.0 for v in values):
                raise InputError(f"{name} must be numbers in [{low:g}, 1], got {list(values)}")
        if not 1 <= self.fir_lags <= 400:
            raise InputError(f"fir_lags must be 1 to 400, got {self.fir_lags}")
        if not self.ridges or any(not (0 < r < np.inf) for r in self.ridges):
            raise InputError(f"ridges must be positive and finite, got {list(self.ridges)}")
        for corner in (self.highpass_hz, *self.force_highpass_hz):
            if not 0 < corner < np.inf:
                raise InputError(f"high-pass corners must be positive, got {corner}")
        if not self.force_highpass_hz:
            raise InputError("force_highpass_hz must name at least one corner")
        if len(set(self.force_highpass_hz)) != len(self.force_highpass_hz):
            raise InputError(f"force_highpass_hz names a corner twice: {self.force_highpass_hz}")
        if not 1 <= self.max_order <= 50 or not 0 <= self.max_delay <= 50:
            raise InputError(
                f"max_order must be 1 to 50 and max_delay 0 to 50, got {self.max_order} "
                f"and {self.max_delay}"
            )
        if self.folds < 2:
            raise InputError(f"folds must be >= 2, got {self.folds}")

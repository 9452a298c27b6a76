"""Sensor chain of the simulator: anti-alias filtering and decimation, calibration errors,
noise, drops, jitter.

The dynamics run at 40 × the output rate (6 kHz for 150 Hz). Every channel, sensors and truth
alike, goes through the same two-stage linear-phase FIR decimator (÷8 then ÷5), so truth and
measurement stay aligned sample for sample. The decimator is causal and streaming (state
carried between chunks); its group delay is exactly :data:`DELAY_OUT` output samples, which the
caller removes by relabelling times.

Calibration errors (off by default) are those of one installation of the sensors on one vehicle
(:func:`draw_sensor_errors`): each accelerometer reads ``a_meas = S·C·R·a`` — R its mounting
misalignment (a small rotation), C its cross-axis sensitivity (I + off-diagonal terms), S its
scale (diag(1 + s)) — and each strain bridge reads its strain times (1 + its gain error).
Being linear and the same for every sample, they are applied after the (linear, per-channel)
anti-alias filter, which is exact.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import signal

from axlebox.errors import InputError
from axlebox.installation import DRAWS, installation_matrix

__all__ = [
    "ACCELEROMETERS",
    "DELAY_OUT",
    "OVERSAMPLE",
    "STRAIN_BRIDGES",
    "STRAIN_FORMS",
    "STRAIN_SECTIONS",
    "Decimator",
    "SensorErrors",
    "SensorOptions",
    "draw_sensor_errors",
]

OVERSAMPLE = 40  # internal rate / output rate
_STAGE1 = signal.firwin(33, 250.0 / 3000.0, window=("kaiser", 5.0))  # at 40·fs: pass ≤ 0.5·fs
_STAGE2 = signal.firwin(177, 68.0 / 375.0, window=("kaiser", 6.0))  # at 5·fs: -40 dB at fs/2
# delay: 16 samples at 40·fs (= 2 at 5·fs) + 88 at 5·fs = 90 at 5·fs = 18 output samples
DELAY_OUT = 18


@dataclass(frozen=True)
class SensorOptions:
    """How the simulated data-acquisition system samples and spoils the signals.

    Parameters
    ----------
    rate_hz
        Output rate of accelerometers, gyro, strain gauges and truth.
    speed_rate_hz
        Rate of the speed sensor.
    drop_rate
        Probability that any one sensor message is lost (truth topics are never dropped).
    jitter_s
        Standard deviation of the header-stamp jitter around the true sample time.
    latency_s
        Transport delay from sample time to log time: this much plus an exponentially
        distributed part with a quarter of its mean (so a few messages arrive out of order).
    noise
        Add sensor noise and bias (the vehicle file's ``[sensors]`` levels).
    acc_scale_error
        Standard deviation of each accelerometer axis's relative scale error s (0.01 = 1 %).
    acc_cross_axis
        Standard deviation of each cross-axis sensitivity (off-diagonal of C, 0.01 = 1 %).
    acc_misalignment
        Standard deviation of each accelerometer's mounting rotation about x, y and z, rad
        (the frame IMU's gyro turns with it).
    strain_gain_error
        Standard deviation of each strain bridge's relative gain error (its calibration; the
        pipeline's strain-to-force conversion does not know it).
    error_seed
        Which installation: the errors are drawn from ``(error_seed, vehicle id)``, so all rides
        of one vehicle share them and another vehicle id or seed gives others.
    strain_form
        How the instrumented wheelset's data-acquisition system delivers the axle strain:
        ``"bridge"`` — two rotating full bridges 90° apart per section (``/ws1_<side>/strain``,
        ``axlebox_msgs/msg/AxleStrain``: a1, b1, a2, b2) — or ``"bend"`` — one de-rotated,
        signed bending strain per section (``/ws1_<side>/bending``,
        ``axlebox_msgs/msg/AxleBending``: bend1 outboard, bend2 inboard). Both come from the
        same moments; everything else in the ride is the same, noise included.
    """

    rate_hz: float = 150.0
    speed_rate_hz: float = 10.0
    drop_rate: float = 0.001
    jitter_s: float = 2e-4
    latency_s: float = 2e-3
    noise: bool = True
    acc_scale_error: float = 0.0
    acc_cross_axis: float = 0.0
    acc_misalignment: float = 0.0
    strain_gain_error: float = 0.0
    error_seed: int = 0
    strain_form: str = "bridge"

    @property
    def has_errors(self) -> bool:
        """Whether any calibration error is switched on."""
        return any(
            x > 0
            for x in (
                self.acc_scale_error,
                self.acc_cross_axis,
                self.acc_misalignment,
                self.strain_gain_error,
            )
        )

    def __post_init__(self) -> None:
        if not self.rate_hz > 0 or not self.speed_rate_hz > 0:
            raise InputError(
                f"sensor rates must be positive, got {self.rate_hz}, {self.speed_rate_hz}"
            )
        if not 0 <= self.drop_rate < 1:
            raise InputError(f"drop_rate must be in [0, 1), got {self.drop_rate}")
        if self.jitter_s < 0 or self.latency_s < 0:
            raise InputError("jitter_s and latency_s must be non-negative")
        for name in ("acc_scale_error", "acc_cross_axis", "strain_gain_error"):
            value = getattr(self, name)
            if not 0 <= value <= 0.2:
                raise InputError(f"{name} must be within 0..0.2 (relative), got {value}")
        if self.strain_form not in STRAIN_FORMS:
            raise InputError(
                f"strain_form must be one of {', '.join(STRAIN_FORMS)}, got {self.strain_form!r}"
            )
        if not 0 <= self.acc_misalignment <= 0.2:
            raise InputError(
                f"acc_misalignment must be within 0..0.2 rad, got {self.acc_misalignment}"
            )


ACCELEROMETERS = ("axlebox_fl", "axlebox_fr", "axlebox_rl", "axlebox_rr", "frame")
STRAIN_BRIDGES = tuple(
    f"ws1_{side}.strain.{k}" for side in ("left", "right") for k in ("a1", "b1", "a2", "b2")
)
STRAIN_SECTIONS = tuple(f"ws1_{side}.bend.{k}" for side in ("left", "right") for k in "12")
STRAIN_FORMS = ("bridge", "bend")


@dataclass(frozen=True)
class SensorErrors:
    """The calibration errors of one installation (see :func:`draw_sensor_errors`).

    ``acc[place]`` is the 3×3 matrix M = S·C·R with ``a_meas = M @ a_true`` (specific force,
    gravity included, in the vehicle axes x forward, y left, z up); ``rotation[place]`` is its
    R alone (the frame gyro reads ``R @ ω``); ``strain_gain[bridge]`` multiplies that bridge's
    strain.
    """

    acc: MappingProxyType[str, NDArray[np.float64]]
    rotation: MappingProxyType[str, NDArray[np.float64]]
    strain_gain: MappingProxyType[str, float]

    def to_dict(self) -> dict[str, Any]:
        """Plain lists, for the ride's ``axlebox.sensor_errors`` metadata."""
        return {
            "acc": {k: m.tolist() for k, m in self.acc.items()},
            "rotation": {k: m.tolist() for k, m in self.rotation.items()},
            "strain_gain": dict(self.strain_gain),
        }


def draw_sensor_errors(options: SensorOptions, vehicle_id: str) -> SensorErrors:
    """The calibration errors of the sensors installed on ``vehicle_id``.

    Per accelerometer (:data:`ACCELEROMETERS`) three scale errors s ~ N(0, acc_scale_error),
    six cross-axis terms ~ N(0, acc_cross_axis) and a rotation vector θ ~ N(0,
    acc_misalignment) per axis; per strain bridge (:data:`STRAIN_BRIDGES`; with
    ``strain_form="bend"`` per section, :data:`STRAIN_SECTIONS`) a gain 1 + g,
    g ~ N(0, strain_gain_error). M = diag(1 + s) · (I + X) · R(θ). The same unit normal draws
    are taken whichever errors are on, so switching one on leaves the others as they were.
    """
    digest = hashlib.sha256(vehicle_id.encode("utf-8")).digest()[:8]
    rng = np.random.default_rng(
        np.random.SeedSequence([options.error_seed, 0xCA11B, int.from_bytes(digest, "little")])
    )
    acc: dict[str, NDArray[np.float64]] = {}
    rot: dict[str, NDArray[np.float64]] = {}
    for place in ACCELEROMETERS:
        acc[place], r = installation_matrix(
            rng.standard_normal(DRAWS),
            scale=options.acc_scale_error,
            cross_axis=options.acc_cross_axis,
            misalignment=options.acc_misalignment,
        )
        rot[place] = r
        acc[place].flags.writeable = False
        r.flags.writeable = False
    gauges = STRAIN_BRIDGES if options.strain_form == "bridge" else STRAIN_SECTIONS
    gains = 1.0 + options.strain_gain_error * rng.standard_normal(len(gauges))
    return SensorErrors(
        MappingProxyType(acc),
        MappingProxyType(rot),
        MappingProxyType({b: float(g) for b, g in zip(gauges, gains, strict=True)}),
    )


class Decimator:
    """Streaming anti-alias filter and ÷40 decimator over the rows of (n, channels) blocks.

    Each stage is a polyphase FIR (``scipy.signal.upfirdn``) that computes only the samples it
    keeps; the last input samples of a block are carried to the next, so feeding blocks whose
    lengths are multiples of 40 gives exactly the output of ``lfilter`` over everything, taken
    every 8th then every 5th sample.
    """

    _STAGES = ((_STAGE1, 8), (_STAGE2, 5))

    def __init__(self, n_channels: int) -> None:
        self._history = [
            np.zeros((-(-(h.size - 1) // down) * down, n_channels)) for h, down in self._STAGES
        ]

    def __call__(self, block: NDArray[np.floating[Any]]) -> NDArray[np.float64]:
        if block.shape[0] % OVERSAMPLE:
            raise InputError(
                f"block length must be a multiple of {OVERSAMPLE}, got {block.shape[0]}"
            )
        x = np.asarray(block, dtype=np.float64)
        for k, (h, down) in enumerate(self._STAGES):
            hist = self._history[k]
            ext = np.concatenate([hist, x])
            first = hist.shape[0] // down
            x = signal.upfirdn(h, ext, down=down, axis=0)[first : first + x.shape[0] // down]
            self._history[k] = ext[ext.shape[0] - hist.shape[0] :]
        return x

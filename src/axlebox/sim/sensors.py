"""Sensor chain of the simulator: anti-alias filtering and decimation, noise, drops, jitter.

The dynamics run at 40 × the output rate (6 kHz for 150 Hz). Every channel, sensors and truth
alike, goes through the same two-stage linear-phase FIR decimator (÷8 then ÷5), so truth and
measurement stay aligned sample for sample. The decimator is causal and streaming (state
carried between chunks); its group delay is exactly :data:`DELAY_OUT` output samples, which the
caller removes by relabelling times.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import signal

from axlebox.errors import InputError

__all__ = ["DELAY_OUT", "OVERSAMPLE", "Decimator", "SensorOptions"]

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
    """

    rate_hz: float = 150.0
    speed_rate_hz: float = 10.0
    drop_rate: float = 0.001
    jitter_s: float = 2e-4
    latency_s: float = 2e-3
    noise: bool = True

    def __post_init__(self) -> None:
        if not self.rate_hz > 0 or not self.speed_rate_hz > 0:
            raise InputError(
                f"sensor rates must be positive, got {self.rate_hz}, {self.speed_rate_hz}"
            )
        if not 0 <= self.drop_rate < 1:
            raise InputError(f"drop_rate must be in [0, 1), got {self.drop_rate}")
        if self.jitter_s < 0 or self.latency_s < 0:
            raise InputError("jitter_s and latency_s must be non-negative")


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

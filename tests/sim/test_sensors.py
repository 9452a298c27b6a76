import numpy as np
import pytest

from axlebox.errors import InputError
from axlebox.sim.sensors import DELAY_OUT, OVERSAMPLE, Decimator, SensorOptions

FS = 150.0


def test_chunked_equals_whole():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(OVERSAMPLE * 900, 3))
    whole = Decimator(3)(x)
    d = Decimator(3)
    parts = [d(x[i : i + OVERSAMPLE * 300]) for i in range(0, x.shape[0], OVERSAMPLE * 300)]
    np.testing.assert_allclose(np.concatenate(parts), whole, rtol=0, atol=1e-14)


def test_polyphase_equals_plain_filter_then_pick():
    from scipy import signal

    from axlebox.sim.sensors import _STAGE1, _STAGE2

    x = np.random.default_rng(1).normal(size=(OVERSAMPLE * 400, 2))
    ref = signal.lfilter(_STAGE2, 1.0, signal.lfilter(_STAGE1, 1.0, x, axis=0)[::8], axis=0)[::5]
    np.testing.assert_allclose(Decimator(2)(x), ref, rtol=0, atol=1e-12)


@pytest.mark.parametrize("freq", [1.0, 10.0, 40.0, 60.0])
def test_passband_gain_and_exact_delay(freq):
    t = np.arange(OVERSAMPLE * 3000) / (FS * OVERSAMPLE)
    x = np.sin(2 * np.pi * freq * t)[:, None]
    y = Decimator(1)(x)[:, 0]
    t_out = np.arange(y.size) / FS - DELAY_OUT / FS
    ref = np.sin(2 * np.pi * freq * t_out)
    steady = slice(200, None)
    np.testing.assert_allclose(y[steady], ref[steady], atol=0.04)


@pytest.mark.parametrize("freq", [80.0, 150.0, 700.0])
def test_out_of_band_content_is_removed(freq):
    t = np.arange(OVERSAMPLE * 3000) / (FS * OVERSAMPLE)
    y = Decimator(1)(np.sin(2 * np.pi * freq * t)[:, None])[200:, 0]
    assert np.abs(y).max() < 0.01  # -40 dB


def test_block_length_must_be_whole_output_samples():
    with pytest.raises(InputError, match="multiple of 40, got 41"):
        Decimator(1)(np.zeros((41, 1)))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"drop_rate": 1.0}, "drop_rate must be in"),
        ({"rate_hz": 0.0}, "rates must be positive"),
        ({"jitter_s": -1.0}, "non-negative"),
    ],
)
def test_bad_sensor_options(kwargs, match):
    with pytest.raises(InputError, match=match):
        SensorOptions(**kwargs)

"""observable_band / highpass_cutoff."""

from __future__ import annotations

import pytest

from axlebox.errors import InputError
from axlebox.process.invert import highpass_cutoff, observable_band


def test_band_at_freight_and_passenger_speeds() -> None:
    slow = observable_band(40 / 3.6, 150.0, lambda_max=25.0)
    assert slow.lambda_min == pytest.approx((40 / 3.6) / 60.0)
    assert slow.f_low == pytest.approx((40 / 3.6) / 25.0)
    assert slow.lambda_max == pytest.approx(25.0)
    assert slow.observable("D1") and not slow.observable("D2")
    assert slow.coverage["D2"] == 0.0 and slow.coverage["D3"] == 0.0
    half = observable_band(20.0, 150.0, highpass_hz=20.0 / 47.0)  # √(25·70) ≈ 41.8 < 47
    assert 0.0 < half.coverage["D2"] < 1.0
    assert "D1 100 %" in half.describe()


def test_highpass_cutoff_is_speed_over_wavelength() -> None:
    assert highpass_cutoff(30.0, 150.0) == pytest.approx(0.2)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"speed": 0.0, "fs": 150.0, "lambda_max": 25.0}, "speed must be"),
        ({"speed": 10.0, "fs": 150.0}, "exactly one of"),
        ({"speed": 10.0, "fs": 150.0, "lambda_max": 25.0, "highpass_hz": 1.0}, "exactly one"),
        ({"speed": 10.0, "fs": 150.0, "lambda_max": 25.0, "margin": 1.5}, "margin"),
        ({"speed": 10.0, "fs": 150.0, "highpass_hz": 70.0}, "nothing is observable"),
    ],
)
def test_bad_band_arguments(kwargs: dict, match: str) -> None:
    with pytest.raises(InputError, match=match):
        observable_band(**kwargs)


def test_unknown_band_name() -> None:
    with pytest.raises(InputError, match="unknown band 'D9'"):
        observable_band(10.0, 150.0, lambda_max=25.0).observable("D9")

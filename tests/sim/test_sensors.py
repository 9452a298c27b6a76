import json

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


# --- calibration errors -------------------------------------------------------------------

QUIET = {"noise": False, "drop_rate": 0.0, "jitter_s": 0.0}
ERRORS = {
    "acc_scale_error": 0.02,
    "acc_cross_axis": 0.01,
    "acc_misalignment": 0.02,
    "strain_gain_error": 0.03,
}


@pytest.fixture(scope="module")
def rides_with_and_without_errors():
    from axlebox.sim import RideSpec, load_vehicle, simulate_ride

    spec = RideSpec("cal", duration_s=2.0, speed_mps=25.0, seed=6)
    vehicle = load_vehicle()
    clean = simulate_ride(spec, vehicle, sensors=SensorOptions(**QUIET))
    spoilt = simulate_ride(spec, vehicle, sensors=SensorOptions(**QUIET, **ERRORS))
    return clean, spoilt


def test_recorded_acceleration_is_scale_cross_rotation_times_true(rides_with_and_without_errors):
    from scipy.spatial.transform import Rotation

    from axlebox.sim import draw_sensor_errors

    clean, spoilt = rides_with_and_without_errors
    errors = draw_sensor_errors(SensorOptions(**ERRORS), "fals-01")
    for place in ("axlebox_fl", "axlebox_fr", "axlebox_rl", "axlebox_rr", "frame"):
        m, r = errors.acc[place], errors.rotation[place]
        # R is a rotation; M·Rᵀ = S·C: C has a unit diagonal, so diag(M·Rᵀ) is 1 + s
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-14)
        assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-14)
        angle = Rotation.from_matrix(np.array(r)).magnitude()  # scipy < 1.14 wants it writable
        assert 0 < angle < 0.2
        sc = m @ r.T
        scale = np.diag(sc)
        assert np.all(np.abs(scale - 1) < 0.1) and np.any(np.abs(scale - 1) > 1e-4)
        cross = sc / scale[:, None]
        assert np.abs(cross[~np.eye(3, dtype=bool)]).max() < 0.05
        kind = slice(3, 6)
        true = clean.topic(f"/{place}/imu").values[:, kind]
        got = spoilt.topic(f"/{place}/imu").values[:, kind]
        np.testing.assert_allclose(got, true @ m.T, rtol=0, atol=1e-12)
        # gravity leaks into x/y through the misalignment: |g| kept, direction turned
        assert got[:, 2].mean() != pytest.approx(true[:, 2].mean(), abs=1e-3)
    gyro_true = clean.topic("/frame/imu").values[:, 0:3]
    gyro_got = spoilt.topic("/frame/imu").values[:, 0:3]
    np.testing.assert_allclose(gyro_got, gyro_true @ errors.rotation["frame"].T, atol=1e-15)


def test_bend_sections_read_with_their_gain_error():
    from axlebox.sim import RideSpec, draw_sensor_errors, load_vehicle, simulate_ride

    spec = RideSpec("cal", duration_s=1.0, speed_mps=25.0, seed=6)
    bend = {**ERRORS, "strain_form": "bend"}
    clean = simulate_ride(spec, load_vehicle(), sensors=SensorOptions(**QUIET, strain_form="bend"))
    spoilt = simulate_ride(spec, load_vehicle(), sensors=SensorOptions(**QUIET, **bend))
    gains = draw_sensor_errors(SensorOptions(**bend), "fals-01").strain_gain
    assert sorted(gains) == [f"ws1_{s}.bend.{k}" for s in ("left", "right") for k in "12"]
    for side in ("left", "right"):
        true = clean.topic(f"/ws1_{side}/bending").values
        got = spoilt.topic(f"/ws1_{side}/bending").values
        for j, k in enumerate("12"):
            g = gains[f"ws1_{side}.bend.{k}"]
            assert g != 1.0
            np.testing.assert_allclose(got[:, j], g * true[:, j], rtol=1e-14, atol=0)
    stored = json.loads(spoilt.metadata["axlebox.sensor_errors"]["json"])
    assert stored["options"]["strain_form"] == "bend"


def test_strain_bridges_read_with_their_gain_error(rides_with_and_without_errors):
    from axlebox.sim import draw_sensor_errors

    clean, spoilt = rides_with_and_without_errors
    gains = draw_sensor_errors(SensorOptions(**ERRORS), "fals-01").strain_gain
    for side in ("left", "right"):
        true = clean.topic(f"/ws1_{side}/strain").values
        got = spoilt.topic(f"/ws1_{side}/strain").values
        for j, k in enumerate(("a1", "b1", "a2", "b2")):
            g = gains[f"ws1_{side}.strain.{k}"]
            assert g != 1.0
            np.testing.assert_allclose(got[:, j], g * true[:, j], rtol=1e-14, atol=0)
    # the truth is the truth
    for name in ("/truth/ws1_left/contact", "/truth/ws2_right/irregularity", "/vehicle/speed"):
        np.testing.assert_array_equal(spoilt.topic(name).values, clean.topic(name).values)


def test_errors_belong_to_the_installation_and_are_recorded(rides_with_and_without_errors):
    import json

    from axlebox.sim import draw_sensor_errors

    clean, spoilt = rides_with_and_without_errors
    assert "axlebox.sensor_errors" not in clean.metadata
    stored = json.loads(spoilt.metadata["axlebox.sensor_errors"]["json"])
    mine = draw_sensor_errors(SensorOptions(**ERRORS), "fals-01")
    np.testing.assert_array_equal(np.array(stored["acc"]["frame"]), mine.acc["frame"])
    assert stored["options"]["strain_gain_error"] == 0.03
    # another ride of the same vehicle has the same sensors; another vehicle other ones
    again = draw_sensor_errors(SensorOptions(**ERRORS), "fals-01")
    other = draw_sensor_errors(SensorOptions(**ERRORS), "fals-02")
    reseeded = draw_sensor_errors(SensorOptions(**ERRORS, error_seed=1), "fals-01")
    np.testing.assert_array_equal(again.acc["axlebox_fl"], mine.acc["axlebox_fl"])
    assert not np.allclose(other.acc["axlebox_fl"], mine.acc["axlebox_fl"])
    assert not np.allclose(reseeded.acc["axlebox_fl"], mine.acc["axlebox_fl"])
    # switching one error on leaves the others' draws as they were
    only_scale = draw_sensor_errors(SensorOptions(acc_scale_error=0.02), "fals-01")
    m = only_scale.acc["frame"]
    np.testing.assert_array_equal(m, np.diag(np.diag(m)))
    np.testing.assert_allclose(
        np.diag(m), np.diag(mine.acc["frame"] @ mine.rotation["frame"].T), rtol=1e-13
    )


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"acc_scale_error": -0.01}, "acc_scale_error must be within 0..0.2"),
        ({"strain_gain_error": 0.5}, "strain_gain_error must be within 0..0.2"),
        ({"strain_form": "rosette"}, "strain_form must be one of bridge, bend, got .rosette."),
        ({"acc_misalignment": 1.0}, "acc_misalignment must be within 0..0.2 rad"),
    ],
)
def test_bad_error_options(kwargs, match):
    with pytest.raises(InputError, match=match):
        SensorOptions(**kwargs)

"""The equations of motion against independent computations: statics, eigenvalues, closed forms."""

import dataclasses

import numpy as np
import pytest

from axlebox.sim import RideSpec, SensorOptions, simulate_ride, synthesise_track
from axlebox.sim.dynamics import N_DOF, integrate, pack_params, rhs, static_state
from axlebox.sim.ride import track_length_needed
from axlebox.vehicle import G

VERTICAL = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10]  # z_c θ φ, 4 wheel ends, 4 rail masses


def jacobian(vehicle, speed):
    p, x0 = pack_params(vehicle), static_state(vehicle)
    n = x0.size
    jac = np.zeros((n, n))
    rec = np.zeros(40)
    for k in range(n):
        step = 1e-7
        hi, lo = x0.copy(), x0.copy()
        hi[k] += step
        lo[k] -= step
        dh, dl = np.zeros(n), np.zeros(n)
        rhs(hi, p, np.zeros(4), np.zeros(4), speed, dh, rec)
        rhs(lo, p, np.zeros(4), np.zeros(4), speed, dl, rec)
        jac[:, k] = (dh - dl) / (2 * step)
    return jac


def vertical_mck(v):
    """Mass, damping and stiffness matrices of the linearised vertical model, assembled by hand."""
    a, b = v.geometry.wheelbase / 2, v.geometry.suspension_half_spacing
    kz, cz = v.suspension.vertical_stiffness, v.suspension.vertical_damping
    q0 = (v.car_body.mass / 4 + v.wheel_end_mass) * G
    k_h = 1.5 * v.contact.hertz_coefficient ** (2 / 3) * q0 ** (1 / 3)  # dF/dδ at δ₀
    m = np.diag(
        [v.car_body.mass, v.car_body.inertia_pitch, v.car_body.inertia_roll]
        + [v.wheel_end_mass] * 4
        + [v.track.mass] * 4
    )
    k = np.zeros((11, 11))
    c = np.zeros((11, 11))
    for i, (x, y) in enumerate([(a, b), (a, -b), (-a, b), (-a, -b)]):
        # suspension between body point (z_c − xθ + yφ) and wheel end i
        g = np.zeros(11)
        g[[0, 1, 2, 3 + i]] = [-1.0, x, -y, 1.0]
        k += kz * np.outer(g, g)
        c += cz * np.outer(g, g)
        # Hertz between wheel end and rail mass; rail mass on the ballast
        h = np.zeros(11)
        h[[3 + i, 7 + i]] = [-1.0, 1.0]
        k += k_h * np.outer(h, h)
        k[7 + i, 7 + i] += v.track.stiffness
        c[7 + i, 7 + i] += v.track.damping
    return m, c, k


@pytest.fixture
def decoupled(vehicle):
    """The wagon with the lateral suspension at CG height, so roll decouples from lateral."""
    return dataclasses.replace(
        vehicle, geometry=dataclasses.replace(vehicle.geometry, suspension_below_cg=0.0)
    )


def test_vertical_eigenvalues_match_hand_assembled_model(decoupled):
    jac = jacobian(decoupled, 20.0)
    idx = VERTICAL + [N_DOF + i for i in VERTICAL]
    sub = jac[np.ix_(idx, idx)]
    m, c, k = vertical_mck(decoupled)
    minv = np.linalg.inv(m)
    a = np.block([[np.zeros((11, 11)), np.eye(11)], [-minv @ k, -minv @ c]])
    got = np.sort_complex(np.linalg.eigvals(sub))
    want = np.sort_complex(np.linalg.eigvals(a))
    np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-3)


def test_undamped_frequencies_and_closed_form_bounce(decoupled):
    m, _, k = vertical_mck(decoupled)
    from scipy.linalg import eigh

    f = np.sqrt(eigh(k, m, eigvals_only=True)) / (2 * np.pi)
    # car-body modes on four suspension springs (contact and track are ~100x stiffer)
    v = decoupled
    kz, a, b = (
        v.suspension.vertical_stiffness,
        v.geometry.wheelbase / 2,
        v.geometry.suspension_half_spacing,
    )
    for omega in (
        np.sqrt(4 * kz / v.car_body.mass),
        np.sqrt(4 * kz * a**2 / v.car_body.inertia_pitch),
        np.sqrt(4 * kz * b**2 / v.car_body.inertia_roll),
    ):
        assert np.min(np.abs(f / (omega / (2 * np.pi)) - 1)) < 0.03
    # the P2 resonance (wheel + rail mass on the track spring) lies inside the 75 Hz band
    p2 = np.sqrt(decoupled.track.stiffness / (decoupled.wheel_end_mass + decoupled.track.mass))
    assert 40 < p2 / (2 * np.pi) < 70
    assert np.any(np.abs(f - p2 / (2 * np.pi)) < 5)


def test_klingel_frequency_of_a_free_wheelset(vehicle):
    """No lateral/yaw suspension, stiff creep: kinematic oscillation ω = V·√(λ/(b·r₀))."""
    free = dataclasses.replace(
        vehicle,
        suspension=dataclasses.replace(
            vehicle.suspension,
            lateral_stiffness=0.0,
            lateral_damping=0.0,
            longitudinal_stiffness=0.0,
            longitudinal_damping=0.0,
        ),
        contact=dataclasses.replace(vehicle.contact, creep_lateral=1e10, creep_longitudinal=1e10),
    )
    speed = 25.0
    lam, b, r0 = free.contact.conicity, free.geometry.contact_half_base, free.geometry.wheel_radius
    expected = speed * np.sqrt(lam / (b * r0))
    ev = np.linalg.eigvals(jacobian(free, speed))
    near = ev[np.abs(np.abs(ev.imag) - expected) < 0.1 * expected]
    assert near.size >= 2
    assert np.abs(near.imag).min() == pytest.approx(expected, rel=0.02)


@pytest.mark.parametrize("speed", [8.0, 20.0, 28.0, 40.0])
def test_default_wagon_is_stable_up_to_above_its_top_speed(vehicle, speed):
    assert np.linalg.eigvals(jacobian(vehicle, speed)).real.max() < 0


def test_free_decay_frequency_equals_linearised_bounce(decoupled):
    """The nonlinear model, let go from a lifted car body, oscillates at the bounce eigenvalue."""
    light = dataclasses.replace(
        decoupled, suspension=dataclasses.replace(decoupled.suspension, vertical_damping=1e3)
    )
    p, x = pack_params(light), static_state(light)
    z0 = x[0]
    x[0] += 0.005  # lift the car body 5 mm and let go
    fs, n = 2000.0, 2 * 4000
    zeros4 = np.zeros((2 * n + 1, 4))
    _, rec = integrate(x, p, 1 / fs, zeros4, zeros4.copy(), np.full(2 * n + 1, 20.0))
    z = rec[:, 27] - z0  # car-body bounce (REC CB_POS)
    up = np.flatnonzero((z[:-1] < 0) & (z[1:] >= 0))
    t_up = (up + -z[up] / (z[up + 1] - z[up])) / fs  # interpolated upward zero crossings
    f_measured = (t_up.size - 1) / (t_up[-1] - t_up[0])
    m, c, k = vertical_mck(light)
    minv = np.linalg.inv(m)
    ev = np.linalg.eigvals(np.block([[np.zeros((11, 11)), np.eye(11)], [-minv @ k, -minv @ c]]))
    guess = np.sqrt(4 * light.suspension.vertical_stiffness / light.car_body.mass)
    bounce = ev[np.argmin(np.abs(ev - 1j * guess))]
    assert t_up.size > 5
    assert f_measured == pytest.approx(bounce.imag / (2 * np.pi), rel=0.01)


def test_static_wheel_load_is_a_quarter_of_the_weight(vehicle):
    spec = RideSpec("static", duration_s=2.0, speed_mps=15.0)
    track = synthesise_track(track_length_needed(spec, vehicle), track_class="smooth")
    ride = simulate_ride(
        spec, vehicle, track=track, sensors=SensorOptions(noise=False, drop_rate=0.0)
    )
    mg4 = vehicle.total_mass * G / 4
    for w in ("ws1_left", "ws1_right", "ws2_left", "ws2_right"):
        q = ride.topic(f"/truth/{w}/contact").values[:, 2]
        assert q.mean() == pytest.approx(mg4, rel=0.01)
        assert q.std() < 1e-3 * mg4
    acc = ride.topic("/axlebox_fl/imu").values
    assert acc[:, 5].mean() == pytest.approx(G, rel=1e-3)  # accelerometers read +g at rest


def test_irregular_track_loads_vary_and_faster_is_rougher(vehicle):
    def q_std(speed):
        spec = RideSpec("r", duration_s=3.0, speed_mps=speed, seed=4)
        ride = simulate_ride(spec, vehicle, sensors=SensorOptions(noise=False))
        return ride.topic("/truth/ws1_left/contact").values[:, 2].std()

    slow, fast = q_std(10.0), q_std(27.0)
    assert slow > 100.0
    assert fast > 1.5 * slow

"""The Y25-like primary suspension against closed forms: coil-nest force-deflection, Lenoir
friction law and its energy per cycle, linear (Coulomb) free decay, statics and bounce of the
empty and loaded wagons."""

import dataclasses

import numpy as np
import pytest

from axlebox.errors import InputError
from axlebox.sim import RideSpec, SensorOptions, builtin_vehicle, simulate_ride, synthesise_track
from axlebox.sim.dynamics import N_DOF, REC, integrate, pack_params, rhs, static_state
from axlebox.sim.ride import track_length_needed
from axlebox.vehicle import G

from .test_dynamics import jacobian

FS_COL = REC["FS"].start  # vertical suspension force of axle box fl


@pytest.fixture(scope="module")
def y25():
    return builtin_vehicle("y25")


@pytest.fixture(scope="module")
def loaded():
    return builtin_vehicle("y25-loaded")


def suspension_force(v, deflection, rate):
    """Force of axle box fl from rhs() with the wheel end moved to give ``deflection`` (m from
    free length) at relative ``rate`` (m/s), the car body held at its static place."""
    x = static_state(v)
    x[3] = x[0] + deflection
    x[N_DOF + 3] = rate
    rec = np.zeros(40)
    rhs(x, pack_params(v), np.zeros(4), np.zeros(4), 20.0, np.zeros(2 * N_DOF), rec)
    return rec[FS_COL]


def without(v, **suspension):
    return dataclasses.replace(v, suspension=dataclasses.replace(v.suspension, **suspension))


def test_coil_nest_force_is_piecewise_linear(y25):
    k1, k2, d2 = 1.0e6, 2.2e6, 0.04  # y25.toml, written out: an independent statement
    for d in np.linspace(-0.01, 0.09, 41):
        want = k1 * d if d <= d2 else k1 * d2 + (k1 + k2) * (d - d2)
        # at rest the damper exerts nothing, whatever the friction (tanh 0 = 0)
        assert suspension_force(y25, d, 0.0) == pytest.approx(want, rel=1e-12, abs=1e-6)
        assert y25.suspension.spring_force(d) == pytest.approx(want, rel=1e-12, abs=1e-6)
        assert y25.suspension.spring_deflection(want) == pytest.approx(d, rel=1e-12, abs=1e-15)


@pytest.mark.parametrize("rate", [-0.2, -0.004, 0.0, 0.001, 0.05])
def test_lenoir_friction_is_proportional_to_the_spring_force(y25, rate):
    s = y25.suspension
    d = 0.03
    f_k = s.vertical_stiffness * d
    want = f_k + s.vertical_damping * rate + 0.08 * f_k * np.tanh(rate / 0.005)
    assert suspension_force(y25, d, rate) == pytest.approx(want, rel=1e-12)
    # sliding fast: Coulomb friction mu * F, on the side that opposes the motion
    fast = suspension_force(without(y25, vertical_damping=0.0), d, np.sign(rate) * 1.0)
    assert fast - f_k == pytest.approx(np.sign(rate) * 0.08 * f_k, rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("name", ["y25", "y25-loaded"])
def test_friction_energy_per_cycle_is_four_mu_f_x(name):
    """Prescribed d = d₀ + X sin ωt: ∮F dd = 4·μ·F₀·X (Coulomb, the k·x part of the normal
    force cancels over a cycle) + π·c·ω·X² (viscous), F₀ the static spring force."""
    v = builtin_vehicle(name)
    s = v.suspension
    d0, amp, omega = v.static_deflection, 0.005, 2 * np.pi * 3.0
    f0 = v.static_spring_force
    t = np.linspace(0.0, 2 * np.pi / omega, 20001)
    d = d0 + amp * np.sin(omega * t)
    rate = amp * omega * np.cos(omega * t)
    force = np.array([suspension_force(v, di, ri) for di, ri in zip(d, rate, strict=True)])
    work = np.trapezoid(force * rate, t)  # ∮ F dd
    want = 4 * s.friction_coefficient * f0 * amp + np.pi * s.vertical_damping * omega * amp**2
    assert work == pytest.approx(want, rel=0.01)
    # the stage the nest works in: empty below the inner coils, loaded on them throughout
    assert (d.max() < s.second_stage_deflection) == (name == "y25")
    assert (d.min() > s.second_stage_deflection) == (name == "y25-loaded")


def test_free_decay_with_friction_is_linear_not_exponential(y25):
    """Car body lifted and let go on friction alone: each cycle takes the same amplitude,
    4·μ·F₀/(k·(1 − μ²)) (energy balance per half cycle; the series contact/track stiffness
    cancels), where a viscous damper would take the same fraction."""
    mu = 0.01
    v = without(y25, friction_coefficient=mu, vertical_damping=0.0)
    p, x = pack_params(v), static_state(v)
    z0 = x[0]
    x[0] += 0.01  # lift 10 mm (the spring stays below the inner coils: 25 + 10 < 40 mm)
    x[3:7] += 0.0001  # roughly the wheel ends' share, so their fast modes start small
    fs, n = 4000.0, 4000 * 4
    zeros4 = np.zeros((2 * n + 1, 4))
    _, rec = integrate(x, p, 1 / fs, zeros4, zeros4.copy(), np.full(2 * n + 1, 20.0))
    z = rec[:, REC["CB_POS"].start] - z0
    peaks = np.flatnonzero((z[1:-1] > z[:-2]) & (z[1:-1] >= z[2:]) & (z[1:-1] > 0)) + 1
    a = z[peaks]
    drop = 4 * mu * v.static_spring_force / (v.suspension.vertical_stiffness * (1 - mu**2))
    a = a[a > 3 * mu * v.static_spring_force / v.suspension.vertical_stiffness]  # before sticking
    assert a.size >= 5
    steps = -np.diff(a)
    np.testing.assert_allclose(steps, drop, rtol=0.02)  # equal steps: a straight envelope
    ratios = a[1:] / a[:-1]
    assert ratios.max() - ratios.min() > 0.1  # an exponential envelope has constant ratios


@pytest.mark.parametrize("name", ["fals", "y25", "y25-loaded"])
def test_static_state_is_an_equilibrium(name):
    """The closed-form statics make every acceleration of the equations of motion vanish."""
    v = builtin_vehicle(name)
    x = static_state(v)
    dxdt = np.zeros(2 * N_DOF)
    rhs(x, pack_params(v), np.zeros(4), np.zeros(4), 20.0, dxdt, np.zeros(40))
    assert np.abs(dxdt[N_DOF:]).max() < 1e-6
    expected = v.static_deflection
    assert x[3] - x[0] == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("name", ["y25", "y25-loaded"])
def test_static_wheel_load_is_a_quarter_of_the_weight(name):
    """Friction and two-stage coils leave the static load m·g/4 (loaded: 22.5 t per axle)."""
    v = builtin_vehicle(name)
    spec = RideSpec("static", duration_s=2.0, speed_mps=15.0)
    track = synthesise_track(track_length_needed(spec, v), track_class="smooth")
    ride = simulate_ride(spec, v, track=track, sensors=SensorOptions(noise=False, drop_rate=0.0))
    mg4 = v.total_mass * G / 4
    axle_load_t = {"y25": 6.4, "y25-loaded": 22.5}[name]
    assert mg4 == pytest.approx(axle_load_t * 1000 * G / 2, rel=1e-9)
    for w in ("ws1_left", "ws1_right", "ws2_left", "ws2_right"):
        q = ride.topic(f"/truth/{w}/contact").values[:, 2]
        assert q.mean() == pytest.approx(mg4, rel=0.01)
        assert q.std() < 1e-3 * mg4


@pytest.mark.parametrize(("name", "inner_engaged"), [("y25", False), ("y25-loaded", True)])
def test_bounce_frequency_is_that_of_the_engaged_stages(name, inner_engaged):
    """Linearised at rest (friction off: its stick phase is no spring), the car-body bounce is
    √(4·k_eff/m_c) with k_eff = k₁ empty and k₁ + k₂ loaded (inner coils engaged at rest)."""
    v = without(builtin_vehicle(name), friction_coefficient=0.0)
    v = dataclasses.replace(v, geometry=dataclasses.replace(v.geometry, suspension_below_cg=0.0))
    s = v.suspension
    k_eff = s.vertical_stiffness + (s.second_stage_stiffness if inner_engaged else 0.0)
    want = np.sqrt(4 * k_eff / v.car_body.mass)
    ev = np.linalg.eigvals(jacobian(v, 20.0))
    bounce = ev[np.argmin(np.abs(ev - 1j * want))]
    assert abs(bounce) == pytest.approx(want, rel=0.02)
    assert {"y25": 3.15, "y25-loaded": 2.76}[name] == pytest.approx(want / (2 * np.pi), abs=0.01)


@pytest.mark.parametrize("name", ["y25", "y25-loaded"])
@pytest.mark.parametrize("speed", [8.0, 28.0, 40.0])
def test_y25_wagons_are_stable_up_to_above_their_top_speed(name, speed):
    assert np.linalg.eigvals(jacobian(builtin_vehicle(name), speed)).real.max() < 0


def test_a_too_stiff_friction_damper_is_refused(loaded):
    stiff = without(loaded, friction_velocity=0.001)
    spec = RideSpec("stiff", duration_s=1.0)
    with pytest.raises(InputError, match=r"raise suspension\.friction_velocity to at least"):
        simulate_ride(spec, stiff)
    # a higher rate (smaller step) takes it
    simulate_ride(spec, stiff, sensors=SensorOptions(rate_hz=300.0, noise=False))

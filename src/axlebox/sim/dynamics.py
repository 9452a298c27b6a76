"""Equations of motion of the 7-body wagon on a moving-mass track, integrated with RK4.

Coordinates (SI, absolute, zero = unloaded geometry; z up, y left, x forward):

====  ==========================================================================
q      meaning
====  ==========================================================================
0-2    car body: bounce z_c, pitch θ, roll φ (laterally it follows the track mean line)
3-6    wheel ends (half wheelset + axle box) vertical z_w, order fl, fr, rl, rr
7-10   effective rail masses under each wheel, vertical z_r
11-14  wheelset 1 lateral y₁, yaw ψ₁; wheelset 2 lateral y₂, yaw ψ₂
====  ==========================================================================

Forces: per axle box one vertical, one lateral and one longitudinal spring-damper to the car
body, the vertical one optionally Y25-like (see :class:`axlebox.vehicle.Suspension`): a
two-stage coil nest F_k = k₁·d + k₂·max(d − d₂, 0) and a Lenoir friction damper
μ·|F_k|·tanh(ḋ/v_ε) beside the viscous c·ḋ (d = wheel end − car-body point, the deflection
from free length); under each wheel a nonlinear Hertz contact F = C_H·max(δ, 0)^1.5 with
δ = z_r + η − z_w (η the rail irregularity), in series with the rail mass on a pad/ballast
spring-damper; lateral creep forces after Kalker's linear theory (f₁₁, f₂₂ scaled with the
wheel load as (Q/Q₀)^(2/3)), conicity λ, and a stiff flange beyond the flange clearance.
The car body's corner displacement at (x, y) below the CG by h is
z_c − x·θ + y·φ (vertical) and y_c + x·ψ_c + h·φ (lateral).
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

from axlebox.vehicle import G, Vehicle

__all__ = ["N_DOF", "N_REC", "REC", "integrate", "pack_params", "rhs", "static_state"]

N_DOF = 15
# What integrate() records at every step (before the step), columns of its output.
REC = {
    "Q": slice(0, 4),  # vertical contact force per wheel, N
    "Y": slice(4, 8),  # lateral contact force per wheel, N (+y = left)
    "FX": slice(8, 12),  # longitudinal creep force per wheel, N
    "ZW_ACC": slice(12, 16),  # wheel-end vertical acceleration, m/s²
    "FS": slice(16, 20),  # vertical suspension force per axle box, N
    "WS_ACC": slice(20, 24),  # ÿ₁, ψ̈₁, ÿ₂, ψ̈₂
    "CB_ACC": slice(24, 27),  # z̈_c, θ̈, φ̈
    "CB_POS": slice(27, 30),  # z_c, θ, φ
    "CB_VEL": slice(30, 33),  # ż_c, θ̇, φ̇
}
N_REC = 33

# Parameter vector layout (pack_params); rhs() unpacks it in this order.
_P = [
    "m_c",
    "i_th",
    "i_ph",
    "a",
    "b_s",
    "h_s",
    "m_u",
    "m_ws",
    "i_ws",
    "k_z",
    "c_z",
    "k_y",
    "c_y",
    "k_x",
    "c_x",
    "m_t",
    "k_t",
    "c_t",
    "c_h",
    "f11",
    "f22",
    "lam",
    "r0",
    "b_w",
    "c_f",
    "k_f",
    "q0",
    "g",
    "mu",
    "v_eps",
    "k_z2",
    "d_z2",
]
_I = {name: i for i, name in enumerate(_P)}


def pack_params(v: Vehicle) -> NDArray[np.float64]:
    """The model parameters as the flat float64 vector rhs() expects."""
    values = {
        "m_c": v.car_body.mass,
        "i_th": v.car_body.inertia_pitch,
        "i_ph": v.car_body.inertia_roll,
        "a": v.geometry.wheelbase / 2,
        "b_s": v.geometry.suspension_half_spacing,
        "h_s": v.geometry.suspension_below_cg,
        "m_u": v.wheel_end_mass,
        "m_ws": v.unsprung.wheelset_mass + 2 * v.unsprung.axle_box_mass,
        "i_ws": v.unsprung.wheelset_yaw_inertia,
        "k_z": v.suspension.vertical_stiffness,
        "c_z": v.suspension.vertical_damping,
        "k_y": v.suspension.lateral_stiffness,
        "c_y": v.suspension.lateral_damping,
        "k_x": v.suspension.longitudinal_stiffness,
        "c_x": v.suspension.longitudinal_damping,
        "m_t": v.track.mass,
        "k_t": v.track.stiffness,
        "c_t": v.track.damping,
        "c_h": v.contact.hertz_coefficient,
        "f11": v.contact.creep_longitudinal,
        "f22": v.contact.creep_lateral,
        "lam": v.contact.conicity,
        "r0": v.geometry.wheel_radius,
        "b_w": v.geometry.contact_half_base,
        "c_f": v.contact.flange_clearance,
        "k_f": v.contact.flange_stiffness,
        "q0": v.static_wheel_load,
        "g": G,
        "mu": v.suspension.friction_coefficient,
        "v_eps": v.suspension.friction_velocity,
        "k_z2": v.suspension.second_stage_stiffness,
        "d_z2": v.suspension.second_stage_deflection,
    }
    return np.array([values[name] for name in _P], dtype=np.float64)


def static_state(v: Vehicle) -> NDArray[np.float64]:
    """Static equilibrium on perfect track (closed form): state vector of length 2·N_DOF.

    Each wheel carries Q₀ = (m_c/4 + m_u)·g, each coil nest m_c·g/4 (the car body's CG is
    centred, so pitch and roll are zero). The friction damper exerts nothing at rest
    (tanh 0 = 0) and the coil nest's force is monotonic piecewise linear in its deflection, so
    the deflection has the closed form :meth:`~axlebox.vehicle.Suspension.spring_deflection`
    (d = F/k₁ below the inner coils' engagement, d₂ + (F − k₁d₂)/(k₁ + k₂) beyond).
    """
    q0 = (v.car_body.mass / 4 + v.wheel_end_mass) * G
    z_r = -(q0 + v.track.mass * G) / v.track.stiffness
    z_w = z_r - (q0 / v.contact.hertz_coefficient) ** (2.0 / 3.0)
    z_c = z_w - v.suspension.spring_deflection(v.car_body.mass * G / 4)
    x = np.zeros(2 * N_DOF)
    x[0] = z_c
    x[3:7] = z_w
    x[7:11] = z_r
    return x


@numba.njit(cache=True)
def rhs(
    x: NDArray[np.float64],
    p: NDArray[np.float64],
    eta: NDArray[np.float64],
    lat: NDArray[np.float64],
    v: float,
    dxdt: NDArray[np.float64],
    rec: NDArray[np.float64],
) -> None:  # pragma: no cover - compiled
    """Time derivative of the state ``x`` into ``dxdt``; forces and accelerations into ``rec``.

    ``eta``: vertical irregularity under the 4 wheels (m); ``lat``: alignment under wheelsets
    1 and 2 and its time derivatives (y_a1, y_a2, ẏ_a1, ẏ_a2); ``v``: forward speed (m/s).
    The car body follows the track's mean line laterally (y_c, ψ_c prescribed from ``lat``).
    """
    m_c, i_th, i_ph, a, b_s, h_s, m_u, m_ws, i_ws = (
        p[0],
        p[1],
        p[2],
        p[3],
        p[4],
        p[5],
        p[6],
        p[7],
        p[8],
    )
    k_z, c_z, k_y, c_y, k_x, c_x = p[9], p[10], p[11], p[12], p[13], p[14]
    m_t, k_t, c_t, c_h, f11, f22 = p[15], p[16], p[17], p[18], p[19], p[20]
    lam, r0, b_w, c_f, k_f, q0, g = p[21], p[22], p[23], p[24], p[25], p[26], p[27]
    mu, v_eps, k_z2, d_z2 = p[28], p[29], p[30], p[31]
    n = 15
    z_c, th, ph = x[0], x[1], x[2]
    vz_c, vth, vph = x[n], x[n + 1], x[n + 2]
    y_c = 0.5 * (lat[0] + lat[1])
    ps = (lat[0] - lat[1]) / (2.0 * a)
    vy_c = 0.5 * (lat[2] + lat[3])
    vps = (lat[2] - lat[3]) / (2.0 * a)
    vv = v if v > 1.0 else 1.0
    qz = -m_c * g
    qth = 0.0
    qph = 0.0
    f_lat0 = 0.0
    f_lat1 = 0.0
    m_yaw0 = 0.0
    m_yaw1 = 0.0
    for i in range(4):
        j = i // 2
        xi = a if j == 0 else -a
        si = 1.0 if i % 2 == 0 else -1.0
        # vertical suspension, force on the car body (+ up)
        z_pt = z_c - xi * th + si * b_s * ph
        vz_pt = vz_c - xi * vth + si * b_s * vph
        d_s = x[3 + i] - z_pt  # deflection from free length, + compression
        v_s = x[n + 3 + i] - vz_pt
        f_k = k_z * d_s
        if k_z2 > 0.0 and d_s > d_z2:  # inner coils engaged
            f_k += k_z2 * (d_s - d_z2)
        f_s = f_k + c_z * v_s
        if mu > 0.0:  # Lenoir link: friction proportional to the spring force
            f_s += mu * abs(f_k) * np.tanh(v_s / v_eps)
        # lateral suspension, force on the wheelset
        y_pt = y_c + xi * ps + h_s * ph
        vy_pt = vy_c + xi * vps + h_s * vph
        f_l = -k_y * (x[11 + 2 * j] - y_pt) - c_y * (x[n + 11 + 2 * j] - vy_pt)
        # longitudinal suspension as yaw moment on the wheelset: -b_s²(k_x Δψ + c_x Δψ̇)
        m_yaw = -b_s * b_s * (k_x * (x[12 + 2 * j] - ps) + c_x * (x[n + 12 + 2 * j] - vps))
        if j == 0:
            f_lat0 += f_l
            m_yaw0 += m_yaw
        else:
            f_lat1 += f_l
            m_yaw1 += m_yaw
        qz += f_s
        qth += -xi * f_s
        qph += si * b_s * f_s - h_s * f_l
        delta = x[7 + i] + eta[i] - x[3 + i]
        f_c = c_h * delta * np.sqrt(delta) if delta > 0.0 else 0.0
        dxdt[3 + i] = x[n + 3 + i]
        dxdt[7 + i] = x[n + 7 + i]
        dxdt[n + 3 + i] = (f_c - f_s) / m_u - g
        dxdt[n + 7 + i] = (-k_t * x[7 + i] - c_t * x[n + 7 + i] - f_c) / m_t - g
        rec[i] = f_c
        rec[12 + i] = dxdt[n + 3 + i]
        rec[16 + i] = f_s
    for j in range(2):
        y = x[11 + 2 * j]
        psi = x[12 + 2 * j]
        vy = x[n + 11 + 2 * j]
        vpsi = x[n + 12 + 2 * j]
        y_r = y - lat[j]
        q_l = rec[2 * j]
        q_r = rec[2 * j + 1]
        s_l = (q_l / q0) ** (2.0 / 3.0) if q_l > 0.0 else 0.0
        s_r = (q_r / q0) ** (2.0 / 3.0) if q_r > 0.0 else 0.0
        slip_y = vy / vv - psi
        slip_x = lam * y_r / r0 + b_w * vpsi / vv
        y_l = -f22 * s_l * slip_y
        y_rt = -f22 * s_r * slip_y
        if y_r > c_f:
            y_l -= k_f * (y_r - c_f)
        elif y_r < -c_f:
            y_rt -= k_f * (y_r + c_f)
        fx_l = f11 * s_l * slip_x
        fx_r = -f11 * s_r * slip_x
        m_creep = -b_w * fx_l + b_w * fx_r
        f_susp = f_lat0 if j == 0 else f_lat1
        m_susp = m_yaw0 if j == 0 else m_yaw1
        dxdt[11 + 2 * j] = vy
        dxdt[12 + 2 * j] = vpsi
        dxdt[n + 11 + 2 * j] = (y_l + y_rt + f_susp) / m_ws
        dxdt[n + 12 + 2 * j] = (m_creep + m_susp) / i_ws
        rec[4 + 2 * j] = y_l
        rec[5 + 2 * j] = y_rt
        rec[8 + 2 * j] = fx_l
        rec[9 + 2 * j] = fx_r
        rec[20 + 2 * j] = dxdt[n + 11 + 2 * j]
        rec[21 + 2 * j] = dxdt[n + 12 + 2 * j]
    for k in range(3):
        dxdt[k] = x[n + k]
    dxdt[n + 0] = qz / m_c
    dxdt[n + 1] = qth / i_th
    dxdt[n + 2] = qph / i_ph
    for k in range(3):
        rec[24 + k] = dxdt[n + k]
        rec[27 + k] = x[k]
        rec[30 + k] = x[n + k]


@numba.njit(cache=True)
def integrate(
    x0: NDArray[np.float64],
    p: NDArray[np.float64],
    dt: float,
    eta: NDArray[np.float64],
    lat: NDArray[np.float64],
    v: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:  # pragma: no cover - compiled
    """Classical RK4 with fixed step ``dt`` over ``n = (len(v) - 1) // 2`` steps.

    ``eta`` (2n+1, 4), ``lat`` (2n+1, 4) and ``v`` (2n+1,) are sampled at every half step.
    Returns the final state and the recorded channels (n, N_REC) at the start of each step.
    """
    n_steps = (v.shape[0] - 1) // 2
    m = x0.shape[0]
    out = np.empty((n_steps, 33))
    x = x0.copy()
    k1 = np.empty(m)
    k2 = np.empty(m)
    k3 = np.empty(m)
    k4 = np.empty(m)
    tmp = np.empty(m)
    scratch = np.empty(33)
    for s in range(n_steps):
        h0, h1, h2 = 2 * s, 2 * s + 1, 2 * s + 2
        rhs(x, p, eta[h0], lat[h0], v[h0], k1, out[s])
        for k in range(m):
            tmp[k] = x[k] + 0.5 * dt * k1[k]
        rhs(tmp, p, eta[h1], lat[h1], v[h1], k2, scratch)
        for k in range(m):
            tmp[k] = x[k] + 0.5 * dt * k2[k]
        rhs(tmp, p, eta[h1], lat[h1], v[h1], k3, scratch)
        for k in range(m):
            tmp[k] = x[k] + dt * k3[k]
        rhs(tmp, p, eta[h2], lat[h2], v[h2], k4, scratch)
        for k in range(m):
            x[k] += dt / 6.0 * (k1[k] + 2.0 * k2[k] + 2.0 * k3[k] + k4[k])
    return x, out

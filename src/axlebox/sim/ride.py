"""One simulated ride: speed profile, track under the wheels, dynamics, sensors, truth.

:func:`simulate_ride` returns a :class:`SimulatedRide`: the topics a data-acquisition system
would record (with noise, drops and stamp jitter) and the ground truth, ready for
:func:`axlebox.sim.mcap_out.write_ride`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from axlebox.errors import InputError
from axlebox.sim.dynamics import REC, integrate, pack_params, static_state
from axlebox.sim.sensors import (
    DELAY_OUT,
    OVERSAMPLE,
    Decimator,
    SensorErrors,
    SensorOptions,
    draw_sensor_errors,
)
from axlebox.sim.track import TrackProfile, route_id_of, synthesise_track
from axlebox.vehicle import G, Vehicle

__all__ = ["LEAD_IN_S", "WHEELS", "RideSpec", "SimulatedRide", "Topic", "simulate_ride"]

FloatArray = NDArray[np.floating[Any]]
WHEELS = ("ws1_left", "ws1_right", "ws2_left", "ws2_right")  # axle boxes fl, fr, rl, rr
BOXES = ("axlebox_fl", "axlebox_fr", "axlebox_rl", "axlebox_rr")
LEAD_IN_S = 2.0  # simulated before the record starts: transients die, irregularity fades in
_CHUNK_OUT = 1500  # output samples integrated per chunk (bounds memory on long rides)


@dataclass(frozen=True)
class RideSpec:
    """What to simulate. Times are int64 ns since the Unix epoch (UTC).

    ``route_id`` None names the route after the track the ride runs on
    (:func:`axlebox.sim.track.route_id_of`), so a route id is never reused for another line.
    ``noise_key`` is the text the ride's noise, drops and jitter are drawn from, with ``seed``
    (None: the ride id); :func:`axlebox.sim.fleet_specs` sets it to the ride's place in its
    fleet, so renaming a ride does not change its data.
    """

    ride_id: str
    vehicle_id: str = "fals-01"
    route_id: str | None = None
    start_time_ns: int = 1_767_225_600_000_000_000  # 2026-01-01T00:00:00Z
    duration_s: float = 20.0
    speed_mps: float = 20.0
    speed_variation: float = 0.0
    track_start_m: float = 0.0
    seed: int = 0
    noise_key: str | None = None

    def __post_init__(self) -> None:
        if not 1.0 <= self.speed_mps <= 100.0:
            raise InputError(f"speed must be within 1..100 m/s, got {self.speed_mps}")
        if not 0 < self.duration_s <= 86400:
            raise InputError(f"duration must be within 0..86400 s, got {self.duration_s}")
        if not 0 <= self.speed_variation <= 0.5:
            raise InputError(f"speed_variation must be within 0..0.5, got {self.speed_variation}")


@dataclass(frozen=True)
class Topic:
    """One recorded topic: message kind, frame id, stamps and field values (one row each)."""

    name: str
    kind: str  # imu, accel (an Imu without gyro), twist, wrench, vector3, point, strain, bend
    frame_id: str
    stamp_ns: NDArray[np.int64]  # header stamps
    log_ns: NDArray[np.int64]  # when the logger received them
    values: FloatArray  # (n, k) in the order of axlebox.sim.messages.FIELDS[kind]


@dataclass(frozen=True)
class SimulatedRide:
    """A ride ready to be written: topics, metadata and the track it ran on."""

    spec: RideSpec
    vehicle: Vehicle
    topics: tuple[Topic, ...]
    track_class: str
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)

    def topic(self, name: str) -> Topic:
        """The topic called ``name``."""
        for t in self.topics:
            if t.name == name:
                return t
        raise KeyError(name)


def _speed(spec: RideSpec, t: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Speed and acceleration at times t (s, from the start of the lead-in)."""
    total = spec.duration_s + LEAD_IN_S
    phase = 2 * np.pi * t / total
    v = spec.speed_mps * (1 + spec.speed_variation * np.sin(phase))
    dv = spec.speed_mps * spec.speed_variation * np.cos(phase) * 2 * np.pi / total
    return v, dv


def _distance(spec: RideSpec, t: FloatArray | float) -> FloatArray:
    """Closed-form integral of _speed from 0 to t."""
    total = spec.duration_s + LEAD_IN_S
    w = 2 * np.pi / total
    return spec.speed_mps * (t + spec.speed_variation * (1 - np.cos(w * t)) / w)


def track_length_needed(spec: RideSpec, vehicle: Vehicle) -> float:
    """Track length (m) a ride needs from x = 0, lead-in and filter tail included."""
    t_end = LEAD_IN_S + spec.duration_s + 1.0
    return spec.track_start_m + vehicle.geometry.wheelbase + float(_distance(spec, t_end)) + 10


def simulate_ride(
    spec: RideSpec,
    vehicle: Vehicle,
    *,
    track: TrackProfile | None = None,
    track_class: str = "ore-high",
    sensors: SensorOptions | None = None,
) -> SimulatedRide:
    """Simulate one ride of the wagon over a track.

    Parameters
    ----------
    spec
        Ride identity, start time, duration, speed and seed.
    vehicle
        Model parameters (:func:`axlebox.sim.load_vehicle`).
    track
        The rail geometry to run on; None synthesises one of ``track_class`` from ``spec.seed``.
        Rides of one route share a track: pass the same profile.
    sensors
        Sampling, calibration errors, noise, drops and jitter (default :class:`SensorOptions`:
        no calibration errors).

    Returns
    -------
    SimulatedRide
        Sensor topics at ``sensors.rate_hz`` (speed at ``speed_rate_hz``) and ``/truth/...``.
        With calibration errors on, their values are in ``metadata["axlebox.sensor_errors"]``.

    Raises
    ------
    InputError
        The track is too short, or the friction damper is too stiff for the integration step.
    """
    sensors = sensors or SensorOptions()
    _check_friction_step(vehicle, 1.0 / (sensors.rate_hz * OVERSAMPLE))
    if track is None:
        track = synthesise_track(
            track_length_needed(spec, vehicle), track_class=track_class, seed=spec.seed
        )
    if spec.route_id is None:
        spec = dataclasses.replace(spec, route_id=route_id_of(track))
    need = track_length_needed(spec, vehicle)
    if track.x[-1] < need:
        raise InputError(
            f"track is {track.x[-1]:.0f} m long, ride {spec.ride_id} needs {need:.0f} m"
        )
    fs = sensors.rate_hz
    dt = 1.0 / (fs * OVERSAMPLE)
    n_out_rec = round(spec.duration_s * fs)
    n_lead = round(LEAD_IN_S * fs)
    n_out_total = n_lead + n_out_rec + DELAY_OUT
    n_out_total += (-n_out_total) % _CHUNK_OUT
    geo = vehicle.geometry
    x_front0 = spec.track_start_m + geo.wheelbase
    fade_end = x_front0 + 0.5 * float(_distance(spec, np.array(LEAD_IN_S)))
    grid = track.x
    ramp = np.clip((grid - spec.track_start_m) / max(fade_end - spec.track_start_m, 1e-9), 0, 1)
    ramp = ramp * ramp * (3 - 2 * ramp)  # smoothstep: irregularity fades in during the lead-in
    left, right, align = track.left * ramp, track.right * ramp, track.alignment * ramp
    d_align = np.gradient(align, track.dx)
    dd_align = np.gradient(d_align, track.dx)

    params = pack_params(vehicle)
    state = static_state(vehicle)
    decim = Decimator(_N_CH)
    out = np.empty((n_out_total, _N_CH))
    steps = _CHUNK_OUT * OVERSAMPLE
    for c in range(n_out_total // _CHUNK_OUT):
        t_half = (c * steps + 0.5 * np.arange(2 * steps + 1)) * dt
        v, dv = _speed(spec, t_half)
        s = _distance(spec, t_half)
        xw = np.stack(
            [
                x_front0 + s,
                x_front0 + s,
                x_front0 - geo.wheelbase + s,
                x_front0 - geo.wheelbase + s,
            ],
            axis=1,
        )
        eta = np.empty_like(xw)
        eta[:, 0::2] = np.interp(xw[:, 0::2], grid, left)
        eta[:, 1::2] = np.interp(xw[:, 1::2], grid, right)
        lat = np.empty((t_half.size, 4))
        lat[:, 0] = np.interp(xw[:, 0], grid, align)
        lat[:, 1] = np.interp(xw[:, 2], grid, align)
        lat[:, 2] = v * np.interp(xw[:, 0], grid, d_align)
        lat[:, 3] = v * np.interp(xw[:, 2], grid, d_align)
        state, rec = integrate(state, params, dt, eta, lat, np.asarray(v, dtype=np.float64))
        k = slice(0, 2 * steps, 2)  # values at the start of each step, like rec
        acc_lat = np.stack(
            [
                v[k] ** 2 * np.interp(xw[k, 0], grid, dd_align) + dv[k] * lat[k, 2] / v[k],
                v[k] ** 2 * np.interp(xw[k, 2], grid, dd_align) + dv[k] * lat[k, 3] / v[k],
            ],
            1,
        )
        block = _channels(rec, eta[k], lat[k], acc_lat, v[k], dv[k], s[k], vehicle)
        out[c * _CHUNK_OUT : (c + 1) * _CHUNK_OUT] = decim(block)
    out = out[n_lead + DELAY_OUT : n_lead + DELAY_OUT + n_out_rec]
    return _assemble(spec, vehicle, out, sensors, track.track_class)


# Channels computed at the internal rate, then decimated together. Order matters (_COLS).
_COLS: list[str] = []
for _w, _b in zip(WHEELS, BOXES, strict=True):
    _COLS += [f"{_b}.acc.x", f"{_b}.acc.y", f"{_b}.acc.z"]
_COLS += [
    "frame.acc.x",
    "frame.acc.y",
    "frame.acc.z",
    "frame.gyro.x",
    "frame.gyro.y",
    "frame.gyro.z",
]
for _side in ("left", "right"):
    _COLS += [f"ws1_{_side}.strain.{k}" for k in ("a1", "b1", "a2", "b2")]
    _COLS += [f"ws1_{_side}.bend.{k}" for k in "12"]  # de-rotated, signed: M_v / (E·W)
for _w in WHEELS:
    _COLS += [
        f"truth.{_w}.force.x",
        f"truth.{_w}.force.y",
        f"truth.{_w}.force.z",
        f"truth.{_w}.irr.y",
        f"truth.{_w}.irr.z",
    ]
_COLS += ["truth.distance", "vehicle.speed"]
_N_CH = len(_COLS)
_COL = {name: i for i, name in enumerate(_COLS)}


_FRICTION_STEP_LIMIT = 1.2  # |λ|·dt of the stick-phase friction mode; RK4 is stable to 2.78


def _check_friction_step(vehicle: Vehicle, dt: float) -> None:
    """Refuse a Lenoir damper whose regularised stick phase is too stiff for explicit RK4.

    Near ḋ = 0 the friction acts as a viscous damper c = μ·F/v_ε between the wheel end and
    the car body; its decay rate c·(1/m_u + 4/m_c) times dt must stay well inside RK4's
    stability interval (2.78), with room for dynamic spring forces above the static one.
    """
    s = vehicle.suspension
    if not s.has_friction:
        return
    c_eq = s.friction_coefficient * vehicle.static_spring_force / s.friction_velocity
    rate = c_eq * (1.0 / vehicle.wheel_end_mass + 4.0 / vehicle.car_body.mass)
    if rate * dt > _FRICTION_STEP_LIMIT:
        v_min = s.friction_velocity * rate * dt / _FRICTION_STEP_LIMIT
        raise InputError(
            f"{vehicle.source}: the friction damper is too stiff for the integration step "
            f"(mu F / v_eps = {c_eq:.3g} N s/m at dt = {dt:.3g} s); raise "
            f"suspension.friction_velocity to at least {v_min:.2g} m/s or the sensor rate"
        )


def _channels(
    rec: FloatArray,
    eta: FloatArray,
    lat: FloatArray,
    acc_lat: FloatArray,
    v: FloatArray,
    dv: FloatArray,
    dist: FloatArray,
    vehicle: Vehicle,
) -> FloatArray:
    """All output channels at the internal rate from the recorded dynamics (n, _N_CH)."""
    geo, axle = vehicle.geometry, vehicle.axle
    n = rec.shape[0]
    out = np.empty((n, _N_CH))
    zw_acc = rec[:, REC["ZW_ACC"]]
    ws_acc = rec[:, REC["WS_ACC"]]
    cb_acc, cb_pos, cb_vel = rec[:, REC["CB_ACC"]], rec[:, REC["CB_POS"]], rec[:, REC["CB_VEL"]]
    a = geo.wheelbase / 2
    for i, box in enumerate(BOXES):
        j, right = divmod(i, 2)
        sign = -1.0 if right else 1.0
        out[:, _COL[f"{box}.acc.x"]] = dv - sign * geo.journal_half_spacing * ws_acc[:, 2 * j + 1]
        out[:, _COL[f"{box}.acc.y"]] = ws_acc[:, 2 * j]
        out[:, _COL[f"{box}.acc.z"]] = zw_acc[:, i] + G
    # car body follows the track mean line laterally: y_c, ψ_c and their accelerations
    ydd_c = 0.5 * (acc_lat[:, 0] + acc_lat[:, 1])
    psdd_c = (acc_lat[:, 0] - acc_lat[:, 1]) / (2 * a)
    psd_c = (lat[:, 2] - lat[:, 3]) / (2 * a)
    xf, hf = geo.frame_sensor_x, geo.frame_sensor_below_cg
    out[:, _COL["frame.acc.x"]] = dv - G * cb_pos[:, 1]
    out[:, _COL["frame.acc.y"]] = ydd_c + xf * psdd_c + hf * cb_acc[:, 2] + G * cb_pos[:, 2]
    out[:, _COL["frame.acc.z"]] = cb_acc[:, 0] - xf * cb_acc[:, 1] + G
    out[:, _COL["frame.gyro.x"]] = cb_vel[:, 2]
    out[:, _COL["frame.gyro.y"]] = cb_vel[:, 1]
    out[:, _COL["frame.gyro.z"]] = psd_c
    # axle bending at two cross-sections of each side of wheelset 1 (see axlebox.sim docs)
    ew = axle.youngs_modulus * axle.section_modulus
    d_w = geo.journal_half_spacing - geo.contact_half_base
    rot = dist / geo.wheel_radius  # axle rotation angle
    cos, sin = np.cos(rot), np.sin(rot)
    q, y, fx, fs = rec[:, REC["Q"]], rec[:, REC["Y"]], rec[:, REC["FX"]], rec[:, REC["FS"]]
    for i, side in enumerate(("left", "right")):
        journal = fs[:, i] + vehicle.unsprung.axle_box_mass * (zw_acc[:, i] + G)  # P
        y_out = y[:, i] if side == "left" else -y[:, i]
        m_v = (journal * axle.section_outboard, journal * d_w - geo.wheel_radius * y_out)
        m_h = (-fx[:, i] * axle.section_outboard, -fx[:, i] * d_w)
        for s in range(2):
            out[:, _COL[f"ws1_{side}.strain.a{s + 1}"]] = (m_v[s] * cos + m_h[s] * sin) / ew
            out[:, _COL[f"ws1_{side}.strain.b{s + 1}"]] = (-m_v[s] * sin + m_h[s] * cos) / ew
            out[:, _COL[f"ws1_{side}.bend.{s + 1}"]] = m_v[s] / ew
    for i, w in enumerate(WHEELS):
        out[:, _COL[f"truth.{w}.force.x"]] = fx[:, i]
        out[:, _COL[f"truth.{w}.force.y"]] = y[:, i]
        out[:, _COL[f"truth.{w}.force.z"]] = q[:, i]
        out[:, _COL[f"truth.{w}.irr.y"]] = lat[:, i // 2]
        out[:, _COL[f"truth.{w}.irr.z"]] = eta[:, i]
    out[:, _COL["truth.distance"]] = dist
    out[:, _COL["vehicle.speed"]] = v
    return out


def _assemble(
    spec: RideSpec, vehicle: Vehicle, out: FloatArray, sensors: SensorOptions, track_class: str
) -> SimulatedRide:
    """Split the decimated channels into topics; add noise, bias, drops and stamp jitter."""
    key = spec.ride_id if spec.noise_key is None else spec.noise_key
    rng = np.random.default_rng(np.random.SeedSequence([spec.seed, 0x5E45, _stable(key)]))
    n = out.shape[0]
    fs = sensors.rate_hz
    t_ns = spec.start_time_ns + np.round(np.arange(n) * (1e9 / fs)).astype(np.int64)
    noise = vehicle.sensors
    dist0 = out[0, _COL["truth.distance"]]
    errors = draw_sensor_errors(sensors, spec.vehicle_id) if sensors.has_errors else None
    if errors is not None:
        out = _miscalibrate(out, errors)

    def col(name: str) -> FloatArray:
        return out[:, _COL[name]]

    def spoil(x: FloatArray, sigma: float, bias: float) -> FloatArray:
        if not sensors.noise:
            return x
        return x + rng.normal(0.0, bias) + rng.normal(0.0, sigma, size=x.shape)

    topics: list[Topic] = []

    def add(
        name: str,
        kind: str,
        frame: str,
        values: FloatArray,
        stamps: NDArray[np.int64],
        *,
        sensor: bool,
    ) -> None:
        if sensor:
            keep = rng.random(stamps.size) >= sensors.drop_rate
            jitter = rng.normal(0.0, sensors.jitter_s, size=stamps.size) * 1e9
            latency = rng.exponential(sensors.latency_s / 4, size=stamps.size) * 1e9
            stamps_j = stamps + np.round(jitter).astype(np.int64)
            log = stamps + np.round(sensors.latency_s * 1e9 + latency).astype(np.int64)
            topics.append(Topic(name, kind, frame, stamps_j[keep], log[keep], values[keep]))
        else:
            topics.append(Topic(name, kind, frame, stamps, stamps.copy(), values))

    for box in BOXES:
        acc = np.stack(
            [spoil(col(f"{box}.acc.{ax}"), noise.acc_noise, noise.acc_bias) for ax in "xyz"], 1
        )
        add(f"/{box}/imu", "accel", box, np.hstack([np.zeros((n, 3)), acc]), t_ns, sensor=True)
    acc = np.stack(
        [spoil(col(f"frame.acc.{ax}"), noise.acc_noise, noise.acc_bias) for ax in "xyz"], 1
    )
    gyro = np.stack(
        [spoil(col(f"frame.gyro.{ax}"), noise.gyro_noise, noise.gyro_bias) for ax in "xyz"], 1
    )
    add("/frame/imu", "imu", "frame", np.hstack([gyro, acc]), t_ns, sensor=True)
    # the bend form's noise has a stream of its own, and the bridges' noise is drawn in both
    # forms: the two forms of a ride share everything else, noise, drops and jitter included
    bend_rng = np.random.default_rng(np.random.SeedSequence([spec.seed, 0xBE4D, _stable(key)]))
    for side in ("left", "right"):
        strain = np.stack(
            [
                spoil(col(f"ws1_{side}.strain.{k}"), noise.strain_noise, noise.strain_bias)
                for k in ("a1", "b1", "a2", "b2")
            ],
            1,
        )
        if sensors.strain_form == "bridge":
            add(f"/ws1_{side}/strain", "strain", f"ws1_{side}", strain, t_ns, sensor=True)
            continue
        bend = np.stack([col(f"ws1_{side}.bend.{k}") for k in "12"], 1)
        if sensors.noise:
            bend = bend + bend_rng.normal(0.0, noise.strain_bias, size=2)
            bend = bend + bend_rng.normal(0.0, noise.strain_noise, size=bend.shape)
        add(f"/ws1_{side}/bending", "bend", f"ws1_{side}", bend, t_ns, sensor=True)
    step = max(1, round(fs / sensors.speed_rate_hz))
    speed = spoil(col("vehicle.speed")[::step], noise.speed_noise, 0.0)
    add("/vehicle/speed", "twist", "vehicle", speed[:, None], t_ns[::step], sensor=True)
    for w in WHEELS:
        force = np.stack([col(f"truth.{w}.force.{ax}") for ax in "xyz"], 1)
        add(f"/truth/{w}/contact", "wrench", w, force, t_ns, sensor=False)
        irr = np.stack([np.zeros(n), col(f"truth.{w}.irr.y"), col(f"truth.{w}.irr.z")], 1)
        add(f"/truth/{w}/irregularity", "vector3", w, irr, t_ns, sensor=False)
    add(
        "/truth/distance",
        "point",
        "track",
        (col("truth.distance") - dist0)[:, None],
        t_ns,
        sensor=False,
    )
    meta = {
        "axlebox.ride": {
            "vehicle": spec.vehicle_id,
            "ride_id": spec.ride_id,
            "route_id": str(spec.route_id),
            "seed": str(spec.seed),
            "track_class": track_class,
            "start_time_ns": str(spec.start_time_ns),
            "duration_s": repr(spec.duration_s),
            "speed_mps": repr(spec.speed_mps),
            "speed_variation": repr(spec.speed_variation),
            "track_start_m": repr(float(spec.track_start_m + vehicle.geometry.wheelbase + dist0)),
            "rate_hz": repr(fs),
            "drop_rate": repr(sensors.drop_rate),
            "jitter_s": repr(sensors.jitter_s),
            "strain_form": sensors.strain_form,
            "simulator": "axlebox.sim",
        },
    }
    if errors is not None:
        meta["axlebox.sensor_errors"] = {
            "json": json.dumps(
                {
                    "options": {
                        "acc_scale_error": sensors.acc_scale_error,
                        "acc_cross_axis": sensors.acc_cross_axis,
                        "acc_misalignment": sensors.acc_misalignment,
                        "strain_gain_error": sensors.strain_gain_error,
                        "strain_form": sensors.strain_form,
                        "error_seed": sensors.error_seed,
                    },
                    **errors.to_dict(),
                },
                sort_keys=True,
            )
        }
    return SimulatedRide(spec, vehicle, tuple(topics), track_class, meta)


def _miscalibrate(out: FloatArray, errors: SensorErrors) -> FloatArray:
    """A copy of the decimated channels as the miscalibrated sensors read them (truth kept)."""
    out = out.copy()
    for place, m in errors.acc.items():
        cols = [_COL[f"{place}.acc.{ax}"] for ax in "xyz"]
        out[:, cols] = out[:, cols] @ m.T
    gyro = [_COL[f"frame.gyro.{ax}"] for ax in "xyz"]
    out[:, gyro] = out[:, gyro] @ errors.rotation["frame"].T
    for bridge, gain in errors.strain_gain.items():
        out[:, _COL[bridge]] *= gain
    return out


def _stable(text: str) -> int:
    """A process-independent integer from a string (Python's hash() is salted)."""
    return int.from_bytes(hashlib.sha256(text.encode("utf-8")).digest()[:8], "little")

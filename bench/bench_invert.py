"""Inversion benchmark (issue 5): causal-inverse throughput and each method's cost and accuracy.

Usage::

    .venv/bin/python -m bench.bench_invert [--n 4000000] [--n-est 300000] [--repeat 3] [--sim]

On a synthetic direct model of the size the order search returns (na = 4, nb = 5, nk = 2,
a complex pair of non-minimum-phase zeros), 150 Hz:

- **throughput** (best of ``--repeat``, after a warm-up): the streaming causal inverse
  (:func:`apply_inverse`, one call and 1 s chunks with the state carried), batch
  :func:`reconstruct` for every method, the estimators (Tikhonov/GCV SISO and 3-channel SIMO,
  augmented Kalman + RTS, Gillijns–De Moor on a minimum-phase pair, FIR MISO fit and apply on
  15 channels) and the Q15/Q31 integer emulation;
- **accuracy**: Pearson correlation and fit of the reconstructed input (5 Hz band-limited)
  from responses with 2 % white noise, every method side by side;
- ``--sim``: a first look on the simulator (the lead's table is the real comparison): ARX
  identified on one ride (120 s, 20 m/s, seed 1), every method applied to another (60 s,
  16 m/s, seed 2, another track), SISO from ``axlebox_fl`` vertical acceleration to the left
  wheel's vertical irregularity and contact force, plus the 15-channel FIR MISO floor. The
  sensor topics are interpolated onto the truth grid here (no ingest), and λ, q are set from
  the identification ride only.
"""

from __future__ import annotations

import argparse
import platform
import time
import warnings
from collections.abc import Callable

import numpy as np
from scipy.signal import butter, lfilter, sosfiltfilt

from axlebox.process.invert import (
    akf_estimate,
    apply_inverse,
    fit_percent,
    fixed_point_filter,
    gdm_estimate,
    invert,
    pearson,
    quantization_error,
    quantize_sos,
    reconstruct,
    tikhonov_deconvolve,
)
from axlebox.process.miso import FeatureSpec, MisoInverse, fit_miso

FS = 150.0
A = np.convolve([1.0, -1.5, 0.7], [1.0, -0.9, 0.3])
B = np.convolve(
    np.convolve([0.0, 0.0, 1.0, -2 * 1.25 * np.cos(0.6), 1.25**2], [1.0, -0.3]), [1, 0.2]
)
B_MIN = np.array([0.0, 0.0, 1.0, 0.5, 0.1])
CHANNELS = [
    (B, A),
    (np.array([0.0, 1.0, 0.5]), np.array([1.0, -1.5, 0.7])),
    (np.array([1.0, -0.3]), np.array([1.0, -1.2, 0.5])),
]


def fir_miso_fit(y: np.ndarray, u: np.ndarray, *, lags: int = 40) -> MisoInverse:
    """The naive two-sided FIR inverse over every channel (axlebox.process.miso, acc only)."""
    chans = {f"c{i}": y[:, i] for i in range(y.shape[1])}
    spec = FeatureSpec(tuple(chans), kinds=("acc",), lags=lags)
    return fit_miso([(chans, np.full(u.size, 20.0), u)], spec, ridge=1e-6, fs=150.0)


def fir_miso_apply(fir: MisoInverse, y: np.ndarray) -> np.ndarray:
    chans = {f"c{i}": y[:, i] for i in range(y.shape[1])}
    return fir.apply(chans, np.full(y.shape[0], 20.0), fs=150.0)


def _best(fn: Callable[[], object], repeat: int) -> float:
    fn()  # warm-up (numba compile, caches)
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def _smooth(n: int, seed: int, f_hz: float = 5.0) -> np.ndarray:
    return sosfiltfilt(
        butter(6, f_hz, fs=FS, output="sos"), np.random.default_rng(seed).standard_normal(n)
    )


def throughput(n: int, n_est: int, repeat: int) -> list[tuple[str, int, float]]:
    rng = np.random.default_rng(0)
    y = rng.standard_normal(n)
    ye = y[:n_est]
    rows: list[tuple[str, int, float]] = []

    inv = invert(B, A, method="reflect")

    def chunked() -> None:
        zi = None
        for lo in range(0, n, 150):
            _, zi = apply_inverse(inv, y[lo : lo + 150], zi=zi)

    def chunked_big() -> None:
        zi = None
        for lo in range(0, n, 65536):
            _, zi = apply_inverse(inv, y[lo : lo + 65536], zi=zi)

    rows.append(
        (
            "apply_inverse, causal (reflect), one call",
            n,
            _best(lambda: apply_inverse(inv, y), repeat),
        )
    )
    rows.append(("apply_inverse, 65 536-sample chunks", n, _best(chunked_big, repeat)))
    rows.append(
        (
            "apply_inverse, 150-sample (1 s) chunks",
            n // 10,
            _best(
                lambda: [apply_inverse(inv, y[i : i + 150]) for i in range(0, n // 10, 150)], repeat
            ),
        )
    )
    del chunked
    pv = invert(B, A, method="preview")
    rows.append(
        (
            f"apply_inverse, preview (FIR {pv.fir.size} taps, {pv.preview} samples)",
            n,
            _best(lambda: apply_inverse(pv, y), repeat),
        )
    )
    for method in ("reflect", "zpetc", "noncausal", "preview"):
        im = invert(B, A, method=method)
        rows.append((f"reconstruct, {method}", n, _best(lambda im=im: reconstruct(im, y), repeat)))
    im = invert(B_MIN, A, method="direct")
    rows.append(
        ("reconstruct, direct (min-phase model)", n, _best(lambda: reconstruct(im, y), repeat))
    )

    rows.append(
        (
            "tikhonov_deconvolve, GCV, block 4096",
            n_est,
            _best(lambda: tikhonov_deconvolve(B, A, ye), repeat),
        )
    )
    y3 = rng.standard_normal((n_est, 3))
    rows.append(
        (
            "tikhonov_deconvolve, 3-channel SIMO, GCV",
            n_est,
            _best(lambda: tikhonov_deconvolve(CHANNELS, None, y3), repeat),
        )
    )
    rows.append(
        (
            "akf_estimate + RTS smoother",
            n_est,
            _best(lambda: akf_estimate([(B, A)], ye, q_input=1e-3, r=1e-4), repeat),
        )
    )
    y2 = rng.standard_normal((n_est, 2))
    mins = [(B_MIN, A), CHANNELS[1]]
    rows.append(("gdm_estimate, 2 channels", n_est, _best(lambda: gdm_estimate(mins, y2), repeat)))
    n_fir = min(n_est, 200_000)
    y15 = rng.standard_normal((n_fir, 15))
    u15 = rng.standard_normal(n_fir)
    rows.append(
        (
            "FIR MISO fit (axlebox.process.miso), 15 channels, ±40",
            n_fir,
            _best(lambda: fir_miso_fit(y15, u15, lags=40), 1),
        )
    )
    fir = fir_miso_fit(y15, u15, lags=40)
    rows.append(
        (
            "FIR MISO apply, 15 channels, ±40",
            n_fir,
            _best(lambda: fir_miso_apply(fir, y15), repeat),
        )
    )
    for fmt in ("q15", "q31"):
        fx = quantize_sos(inv.sos, fmt=fmt, x_ref=ye)
        rows.append(
            (
                f"fixed_point_filter, {fmt}",
                n_est,
                _best(lambda fx=fx: fixed_point_filter(fx, ye), repeat),
            )
        )
    return rows


def accuracy(n: int = 60000) -> list[tuple[str, float, float]]:
    u = _smooth(n, 1)
    rng = np.random.default_rng(2)
    y_all = np.column_stack([lfilter(b, a, u) for b, a in CHANNELS])
    sd = 0.02 * y_all.std(axis=0)
    y_all = y_all + sd * rng.standard_normal(y_all.shape)
    y = y_all[:, 0]
    cut = slice(200, n - 200)

    def row(name: str, est: np.ndarray) -> tuple[str, float, float]:
        return name, pearson(u[cut], est[cut]), fit_percent(u[cut], est[cut])

    rows = [
        row(f"invert {m}", reconstruct(invert(B, A, method=m), y))
        for m in ("reflect", "zpetc", "noncausal", "preview")
    ]
    rows.append(
        row(
            "invert reflect, align=False (the paper)",
            reconstruct(invert(B, A, method="reflect", align=False), y),
        )
    )
    for order in (0, 2):
        rows.append(
            row(f"tikhonov GCV, order {order}", tikhonov_deconvolve(B, A, y, order=order).u)
        )
    rows.append(
        row("akf + RTS (q_input 1e-3)", akf_estimate([(B, A)], y, q_input=1e-3, r=sd[0] ** 2).u)
    )
    rows.append(
        row(
            "tikhonov GCV, 3-channel SIMO, order 2",
            tikhonov_deconvolve(CHANNELS, None, y_all, order=2).u,
        )
    )
    half = n // 2
    fir = fir_miso_fit(y_all[:half], u[:half], lags=40)
    u_fir = fir_miso_apply(fir, y_all)
    cut2 = slice(half + 200, n - 200)
    rows.append(
        (
            "FIR MISO ±40, 3 channels (fit on 1st half, scored on 2nd)",
            pearson(u[cut2], u_fir[cut2]),
            fit_percent(u[cut2], u_fir[cut2]),
        )
    )
    return rows


def _sim_grid(ride: object) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
    tr = ride.topic("/truth/ws1_left/contact")  # type: ignore[attr-defined]
    t = tr.stamp_ns
    acc = {}
    for box in ("axlebox_fl", "axlebox_fr", "axlebox_rl", "axlebox_rr", "frame"):
        tp = ride.topic(f"/{box}/imu")  # type: ignore[attr-defined]
        for i, ax in enumerate("xyz"):
            acc[f"{box}.{ax}"] = np.interp(t, tp.stamp_ns, tp.values[:, 3 + i])
    irr = ride.topic("/truth/ws1_left/irregularity").values[:, 2]  # type: ignore[attr-defined]
    return acc, tr.values[:, 2], irr


def simulator_table() -> list[tuple[str, str, float, float]]:
    from axlebox.process.invert import score
    from axlebox.process.sysid import arx
    from axlebox.sim import RideSpec, load_vehicle, simulate_ride

    veh = load_vehicle()
    v_val = 16.0
    ident = _sim_grid(simulate_ride(RideSpec("id", duration_s=120, speed_mps=20.0, seed=1), veh))
    valid = _sim_grid(simulate_ride(RideSpec("va", duration_s=60, speed_mps=v_val, seed=2), veh))
    keys = sorted(ident[0])
    y_all = np.column_stack([ident[0][k] for k in keys])
    yv_all = np.column_stack([valid[0][k] for k in keys])
    rows = []
    for target, idx, hp in (("irregularity z", 2, 0.3), ("contact force z", 1, None)):
        u = ident[idx] - ident[idx].mean()
        uv = valid[idx] - valid[idx].mean()
        y = ident[0]["axlebox_fl.z"] - ident[0]["axlebox_fl.z"].mean()
        yv = valid[0]["axlebox_fl.z"] - valid[0]["axlebox_fl.z"].mean()
        model = arx(y, u, 8, 8, 0, Ts=1 / FS)
        b, a = model.to_ba()
        r_var = float(np.var(y - model.simulate(u)))
        q_in = float(np.var(np.diff(u)))

        def sc(est: np.ndarray, uv: np.ndarray = uv) -> tuple[float, float]:
            band = score(uv, est, fs=FS, band_m=(3.0, 25.0), speed=v_val, trim=600).pearson
            wide = score(uv, est, fs=FS, band_hz=(0.5, 30.0), trim=600).pearson
            return band, wide

        for m in ("reflect", "zpetc", "noncausal", "preview"):
            try:
                inv = invert(b, a, method=m, ts=1 / FS, highpass_hz=hp, max_preview=4096)
            except Exception as err:
                rows.append((target, f"invert {m}: {str(err)[:40]}", float("nan"), float("nan")))
                continue
            rows.append((target, f"invert {m}", *sc(reconstruct(inv, yv))))
        for lam in ("gcv", 1e-6):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                est = tikhonov_deconvolve(b, a, yv, lam=lam).u
            rows.append((target, f"tikhonov λ={lam}", *sc(est)))
        akf = akf_estimate([(b, a)], yv, q_input=q_in, r=r_var).u
        rows.append((target, "akf + RTS", *sc(akf)))
        fir = fir_miso_fit(y_all, u, lags=40)
        rows.append((target, "FIR MISO ±40, 15 channels", *sc(fir_miso_apply(fir, yv_all))))
    return rows


def highpass_variants() -> list[tuple[str, bool, float]]:
    """Irregularity, SISO reflect: identify on raw vs high-passed input; causal vs zero-phase."""
    from scipy.signal import sosfiltfilt as zero_phase

    from axlebox.process.invert import score
    from axlebox.process.sysid import arx
    from axlebox.sim import RideSpec, load_vehicle, simulate_ride

    veh = load_vehicle()
    ident = _sim_grid(simulate_ride(RideSpec("id", duration_s=120, speed_mps=20.0, seed=1), veh))
    valid = _sim_grid(simulate_ride(RideSpec("va", duration_s=60, speed_mps=16.0, seed=2), veh))
    hp = butter(2, 0.3, btype="highpass", fs=FS, output="sos")
    u = ident[2] - ident[2].mean()
    truth = zero_phase(hp, valid[2] - valid[2].mean())
    y = ident[0]["axlebox_fl.z"] - ident[0]["axlebox_fl.z"].mean()
    yv = valid[0]["axlebox_fl.z"] - valid[0]["axlebox_fl.z"].mean()
    rows = []
    for label, ui in (("raw", u), ("high-passed", zero_phase(hp, u))):
        for na, nb in ((3, 10), (8, 8)):
            b, a = arx(y, ui, na, nb, 0, Ts=1 / FS).to_ba()
            inv = invert(b, a, method="reflect", ts=1 / FS, highpass_hz=0.3)
            for zp in (False, True):
                est = reconstruct(inv, yv, zero_phase=zp)
                rho = score(truth, est, fs=FS, band_m=(3.0, 25.0), speed=16.0, trim=600).pearson
                rows.append((f"ARX({na}, {nb}, 0) on {label} irregularity", zp, rho))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=4_000_000)
    ap.add_argument("--n-est", type=int, default=300_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--sim", action="store_true", help="also the simulator first look")
    ap.add_argument("--sim-only", action="store_true", help="only the simulator tables")
    args = ap.parse_args()
    if args.sim_only:
        _print_sim()
        return
    cpu = platform.processor() or platform.machine()
    print(f"# {platform.platform()} · {cpu} · numpy {np.__version__}")
    print("\n| case | samples | best s | M samples/s |\n|---|---:|---:|---:|")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # white-noise "responses": GCV rightly warns; timing only
        rows = throughput(args.n, args.n_est, args.repeat)
    for name, n, t in rows:
        print(f"| {name} | {n:,} | {t:.4f} | {n / t / 1e6:.2f} |")
    print("\n| method (2 % noise, 5 Hz input) | Pearson | fit % |\n|---|---:|---:|")
    for name, rho, fit in accuracy():
        print(f"| {name} | {rho:.4f} | {fit:.1f} |")
    inv = invert(B, A)
    y = lfilter(B, A, _smooth(40000, 3, 20.0))
    print("\n| fixed point (reflect inverse, 20 Hz input) | SNR dB | rms error | bound | within |")
    print("|---|---:|---:|---:|---|")
    for fmt in ("q15", "q31"):
        rep = quantization_error(quantize_sos(inv.sos, fmt=fmt, x_ref=y), inv.sos, y)
        cells = f"{rep.snr_db:.1f} | {rep.rms_error:.3g} | {rep.bound:.3g} | {rep.within_bound}"
        print(f"| {fmt} | {cells} |")
    if args.sim:
        _print_sim()


def _print_sim() -> None:
    head = "| input (validation ride, 16 m/s) | method | Pearson D1 3–25 m | Pearson 0.5–30 Hz |"
    print("\n" + head + "\n|---|---|---:|---:|")
    for target, name, band, wide in simulator_table():
        print(f"| {target} | {name} | {band:.3f} | {wide:.3f} |")
    head = "| irregularity, reflect, highpass_hz 0.3 | zero_phase | Pearson D1 vs HP'd truth |"
    print("\n" + head + "\n|---|---|---:|")
    for label, zp, rho in highpass_variants():
        print(f"| {label} | {zp} | {rho:.3f} |")


if __name__ == "__main__":
    main()

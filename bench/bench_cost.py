"""What a nightly batch costs, counting every process: core-seconds per ride-hour and peak memory.

Usage::

    .venv/bin/python -m bench.bench_cost [--cases 10s,10min,1h] [--workers 1] [--keep] [--rerun]
    .venv/bin/python -m bench.bench_cost --scaling
    .venv/bin/python -m bench.bench_cost --startup

Each case runs ``python -m axlebox batch LOGS --model M --out <fresh> --workers N -q`` as a
child of this process, which is made a *child subreaper* (``prctl(PR_SET_CHILD_SUBREAPER)``):
the forkserver and the pool workers, even once orphaned, are reaped here, so
``getrusage(RUSAGE_CHILDREN)`` after the batch holds the user + system CPU of every process the
batch started. Memory: the summed resident set (``/proc/<pid>/statm``) of all descendants, polled
every 20 ms; its peak is reported (a sampled peak: a spike shorter than 20 ms can be missed). The
sum counts a page shared by the forkserver and its forked workers once per process; the summed
proportional set (``Pss`` of ``/proc/<pid>/smaps_rollup``: a shared page split among its
sharers), polled alongside, is what the processes hold together — the machine's memory.

Cases (simulated with ``axlebox simulate``, kept in ``bench/out/cost/``; the demo's eight
targets, forces and both rails' vertical and lateral irregularities, fitted once on four 20 s
rides):

- ``10s``: 100 rides of 10 s (fixed per-ride costs dominate);
- ``10min``: one ride of 600 s; ``1h``: one ride of 3600 s; ``8h`` (only when asked): 28 800 s.

``--scaling``: 200 × 10 s and 4 × 1 h rides on a pool of 1 and of 2 workers and on a Dask
``LocalCluster`` (2 worker processes × 1 thread, started by a driver around ``axlebox batch
--scheduler``, so its scheduler and nannies are counted too), and a fleet-night projection.

Also prints, from ``report.json``, the worker seconds per stage. The command's exit code must be
0. Prints Markdown for ``bench/RESULTS.md`` and writes ``bench/out/cost/results.json``.

``--rerun``: after each case, the same batch again into the same output — every ride skipped,
as a night rerun after a crash or with nothing new: the batch's fixed costs alone (the row
``<case>, rerun``; its core-seconds per ride-hour are per hour of the logs it skipped).

``--startup``: ``axlebox ingest`` of a 1-hour single-IMU log (540 000 Imu messages, the
ingest benchmark's generator with one topic) as a whole process (median of 5, wall and CPU)
against ``ingest_file`` of the same file in a warm process (imports done, median of 5, wall and
CPU); and ``axlebox --help``.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import os
import platform
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent
OUT = ROOT / "out" / "cost"
#: case → (rides, seconds each, simulator seed); one ride at 60 km/h, several at 60..90 km/h
CASES = {
    "10s": (100, 10.0, 3),
    "10min": (1, 600.0, 3),
    "1h": (1, 3600.0, 3),
    "8h": (1, 28800.0, 3),
    "200x10s": (200, 10.0, 3),
    "4x1h": (4, 3600.0, 4),
}
#: A Dask LocalCluster of 2 worker processes × 1 thread around one batch (``--scaling``)
DASK_DRIVER = """
import subprocess, sys
from distributed import LocalCluster
with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as c:
    sys.exit(subprocess.call([sys.executable, "-m", "axlebox", "batch", *sys.argv[1:],
                              "--scheduler", c.scheduler_address]))
"""
PR_SET_CHILD_SUBREAPER = 36
PAGE = os.sysconf("SC_PAGE_SIZE")


def _axlebox(*args: str) -> list[str]:
    return [sys.executable, "-m", "axlebox", *args]


def _logs(name: str) -> Path:
    rides, duration, seed = CASES[name]
    logs = OUT / f"logs-{name}"
    if len(list(logs.glob("*.mcap"))) != rides:
        shutil.rmtree(logs, ignore_errors=True)
        cmd = ["simulate", "--out", str(logs), "--rides", str(rides), "--duration", f"{duration:g}"]
        speed = "60" if rides == 1 else "60..90"
        subprocess.run(_axlebox(*cmd, "--speed-kmh", speed, "--seed", str(seed), "-q"), check=True)
    return logs


def _model() -> Path:
    model = OUT / "model.json"
    if not model.exists():
        logs = OUT / "fit-logs"
        if len(list(logs.glob("*.mcap"))) != 4:
            cmd = ["simulate", "--out", str(logs), "--rides", "4", "--duration", "20", "-q"]
            subprocess.run(_axlebox(*cmd, "--seed", "8"), check=True)
        from axlebox.demo import DEMO_TARGETS
        from axlebox.process.pipeline import fit_files

        fit_files(sorted(logs.glob("*.mcap")), model, targets=DEMO_TARGETS)
    return model


def _descendants(root: int) -> list[int]:
    """Every live process below ``root`` (orphans reparented to us included)."""
    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat", "rb") as f:
                ppid = int(f.read().rsplit(b")", 1)[1].split()[1])
        except (OSError, IndexError, ValueError):
            continue
        children.setdefault(ppid, []).append(int(entry))
    out, todo = [], [root]
    while todo:
        for c in children.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


def _rss(pids: list[int]) -> tuple[int, int]:
    """Summed resident and proportional set sizes (bytes) of ``pids``."""
    rss = pss = 0
    for pid in pids:
        try:
            with open(f"/proc/{pid}/statm", "rb") as f:
                rss += int(f.read().split()[1]) * PAGE
            with open(f"/proc/{pid}/smaps_rollup", "rb") as f:
                pss += next(int(ln.split()[1]) for ln in f if ln.startswith(b"Pss:")) * 1024
        except (OSError, IndexError, ValueError, StopIteration):
            pass
    return rss, pss


def measure(cmd: list[str], *, quiet: bool = False) -> dict[str, float]:
    """Run ``cmd``; CPU of it and every descendant, its wall time and the peak summed RSS and
    PSS."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL if quiet else None)
    peak = peak_pss = 0
    me = os.getpid()
    while proc.poll() is None:
        rss, pss = _rss(_descendants(me))
        peak, peak_pss = max(peak, rss), max(peak_pss, pss)
        time.sleep(0.02)
    wall = time.perf_counter() - t0
    while True:  # orphans (the forkserver) reparented to this subreaper: wait for them too
        left = _descendants(me)
        if not left:
            break
        rss, pss = _rss(left)
        peak, peak_pss = max(peak, rss), max(peak_pss, pss)
        try:
            os.waitpid(-1, 0)
        except ChildProcessError:
            time.sleep(0.02)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} exited {proc.returncode}")
    return {
        "wall_s": wall,
        "cpu_s": (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime),
        "peak_rss_mb": peak / 1e6,
        "peak_pss_mb": peak_pss / 1e6,
    }


def run_case(
    name: str, model: Path, workers: int | str, keep: bool, *, again: bool = False
) -> dict[str, Any]:
    """One batch over case ``name``'s logs; ``workers`` a count or ``"dask"``; ``again``: the
    same batch a second time into the same output (every ride skipped, as a rerun night)."""
    rides, duration, _ = CASES[name]
    logs = _logs(name)
    out = OUT / f"run-{name}"
    if not again:
        shutil.rmtree(out, ignore_errors=True)
    cmd = ["batch", str(logs), "--model", str(model), "--out", str(out), "-q"]
    if workers == "dask":
        got: dict[str, Any] = dict(measure([sys.executable, "-c", DASK_DRIVER, *cmd[1:]]))
    else:
        got = dict(measure(_axlebox(*cmd, "--workers", str(workers))))
    report = json.loads((out / "report.json").read_text())
    ride_h = rides * duration / 3600
    got.update(
        case=f"{name}, rerun" if again else name,
        rides=rides,
        duration_s=duration,
        workers=workers,
        core_s_per_ride_hour=got["cpu_s"] / ride_h,
        stage_s=report["stage_s"],
        stage_core_s_per_ride_hour=sum(report["stage_s"].values()) / ride_h,
        output_mb=sum(p.stat().st_size for p in out.rglob("*.parquet")) / 1e6,
        input_mb=sum(p.stat().st_size for p in logs.glob("*.mcap")) / 1e6,
    )
    if not keep:
        shutil.rmtree(out, ignore_errors=True)
    return got


def startup() -> list[str]:
    """Whole-process ``axlebox ingest`` vs in-process ``ingest_file``, and ``--help``."""
    import statistics

    from bench.bench_ingest import make_file

    log = make_file(540_000, topics=1, out=OUT)  # an hour of one Imu topic at 150 Hz
    out = OUT / "startup"
    whole = [measure(_axlebox("ingest", str(log), "--out", str(out), "-q")) for _ in range(5)]
    helps = [measure(_axlebox("--help"), quiet=True) for _ in range(5)]
    code = (
        "import time, statistics, sys\n"
        "from axlebox.ingest import ingest_file\n"
        f"ingest_file({str(log)!r}, {str(out)!r})\n"
        "ts, cs = [], []\n"
        "for _ in range(5):\n"
        "    t0, c0 = time.perf_counter(), time.process_time()\n"
        f"    ingest_file({str(log)!r}, {str(out)!r})\n"
        "    ts.append(time.perf_counter() - t0)\n"
        "    cs.append(time.process_time() - c0)\n"
        "print(statistics.median(ts), statistics.median(cs))\n"
    )
    inproc, inproc_cpu = map(
        float,
        subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, check=True
        ).stdout.split()[-2:],
    )
    wall = statistics.median(r["wall_s"] for r in whole)
    cpu = statistics.median(r["cpu_s"] for r in whole)
    return [
        "| what | median of 5 |",
        "|---|---:|",
        f"| `axlebox --help`, wall | {statistics.median(r['wall_s'] for r in helps):.3f} s |",
        f"| `axlebox ingest` 1 h single-IMU log, whole process, wall | {wall:.2f} s |",
        f"| the same, CPU of the process | {cpu:.2f} s |",
        f"| `ingest_file` in a warm process, wall | {inproc:.2f} s |",
        f"| the same, CPU | {inproc_cpu:.2f} s |",
        f"| **whole process / in-process, wall** | **{wall / inproc:.2f}×** |",
        f"| whole process / in-process, CPU | {cpu / inproc_cpu:.2f}× |",
    ]


def scaling(model: Path) -> list[str]:
    """Wall and CPU of the same batch on each engine, and a fleet-night projection."""
    engines: list[int | str] = [1, 2, "dask"]
    lines = [
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {platform.platform()}, "
        f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}",
        "",
        "| rides | engine | wall s | CPU s, all processes | core-s / ride-hour | "
        "speed-up vs 1 worker | peak RSS, all processes | peak PSS |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    rows = {}
    for case in ("200x10s", "4x1h"):
        for engine in engines:
            r = rows[case, engine] = run_case(case, model, engine, keep=False)
            name = (
                "Dask LocalCluster, 2 processes × 1 thread"
                if engine == "dask"
                else (f"pool, {engine} worker{'s' * (engine != 1)}")
            )
            lines.append(
                f"| {r['rides']} × {r['duration_s']:g} s | {name} | {r['wall_s']:.1f} | "
                f"{r['cpu_s']:.1f} | {r['core_s_per_ride_hour']:.1f} | "
                f"{rows[case, 1]['wall_s'] / r['wall_s']:.2f}× | {r['peak_rss_mb']:.0f} MB | "
                f"{r['peak_pss_mb']:.0f} MB |"
            )
    per_h = rows["4x1h", 1]["core_s_per_ride_hour"]
    eff = rows["4x1h", 1]["wall_s"] / (2 * rows["4x1h", 2]["wall_s"])
    night = 100 * 8 * per_h / 3600  # core-hours for 100 vehicles × 8 h
    lines += [
        "",
        f"Projection, 100 vehicles × 8 h = 800 ride-hours at the 1 h rides' measured "
        f"{per_h:.1f} core-s per ride-hour (every process counted; assumes 8 h logs cost what "
        f"1 h logs cost per hour, which memory does not yet allow on one worker, and "
        f"{100 * eff:.0f} % parallel efficiency as measured here on 2 shared cores): "
        f"**{night:.1f} core-hours**, "
        + ", ".join(f"{c} cores {night / (c * eff):.2f} h" for c in (8, 16, 32, 64))
        + " of wall time.",
    ]
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default="10s,10min,1h")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--keep", action="store_true", help="keep the batch outputs")
    parser.add_argument("--startup", action="store_true", help="the start-up case only")
    parser.add_argument(
        "--rerun",
        action="store_true",
        help="after each case, the same batch again into its output (every ride skipped)",
    )
    parser.add_argument(
        "--scaling",
        action="store_true",
        help="200 × 10 s and 4 × 1 h rides on 1 and 2 workers and a Dask LocalCluster",
    )
    args = parser.parse_args()
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0) != 0:
        raise SystemExit("prctl(PR_SET_CHILD_SUBREAPER) failed: CPU of orphans would be lost")
    OUT.mkdir(parents=True, exist_ok=True)
    if args.startup:
        print("\n".join(startup()))
        return
    model = _model()
    if args.scaling:
        print("\n".join(scaling(model)))
        return
    rows = []
    for c in args.cases.split(","):
        rows.append(run_case(c, model, args.workers, args.keep or args.rerun))
        if args.rerun:
            rows.append(run_case(c, model, args.workers, args.keep, again=True))
    (OUT / "results.json").write_text(json.dumps(rows, indent=2))
    print(
        f"\n{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {platform.platform()}, "
        f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}\n"
    )
    stages = ("ingest", "reconstruct", "write", "export")
    print(
        "| case | rides × s | wall s | CPU s, all processes | **core-s / ride-hour** | "
        "in stages | peak RSS, all processes | peak PSS | " + " | ".join(stages) + " |"
    )
    print("|---|---|---:|---:|---:|---:|---:|---:|" + "---:|" * len(stages))
    for r in rows:
        per = [r["stage_s"].get(s, 0.0) / r["rides"] for s in stages]
        print(
            f"| {r['case']} | {r['rides']} × {r['duration_s']:g} | {r['wall_s']:.1f} | "
            f"{r['cpu_s']:.1f} | **{r['core_s_per_ride_hour']:.1f}** | "
            f"{r['stage_core_s_per_ride_hour']:.1f} | {r['peak_rss_mb']:.0f} MB | "
            f"{r['peak_pss_mb']:.0f} MB | " + " | ".join(f"{p:.3f}" for p in per) + " |"
        )
    print("\nstage columns: worker seconds per ride")


if __name__ == "__main__":
    main()

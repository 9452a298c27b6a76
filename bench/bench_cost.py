"""What a nightly batch costs, counting every process: core-seconds per ride-hour and peak memory.

Usage::

    .venv/bin/python -m bench.bench_cost [--cases 10s,10min,1h] [--workers 1] [--keep]

Each case runs ``python -m axlebox batch LOGS --model M --out <fresh> --workers N -q`` as a
child of this process, which is made a *child subreaper* (``prctl(PR_SET_CHILD_SUBREAPER)``):
the forkserver and the pool workers, even once orphaned, are reaped here, so
``getrusage(RUSAGE_CHILDREN)`` after the batch holds the user + system CPU of every process the
batch started. Memory: the summed resident set (``/proc/<pid>/statm``) of all descendants, polled
every 20 ms; its peak is reported (a sampled peak: a spike shorter than 20 ms can be missed).

Cases (simulated with ``axlebox simulate``, kept in ``bench/out/cost/``; the six-target model of
the demo, forces and both rails' vertical and lateral irregularities, fitted once on four 20 s
rides):

- ``10s``: 100 rides of 10 s (fixed per-ride costs dominate);
- ``10min``: one ride of 600 s; ``1h``: one ride of 3600 s; ``8h`` (only when asked): 28 800 s.

Also prints, from ``report.json``, the worker seconds per stage. The command's exit code must be
0. Prints Markdown for ``bench/RESULTS.md`` and writes ``bench/out/cost/results.json``.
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
CASES = {"10s": (100, 10.0), "10min": (1, 600.0), "1h": (1, 3600.0), "8h": (1, 28800.0)}
PR_SET_CHILD_SUBREAPER = 36
PAGE = os.sysconf("SC_PAGE_SIZE")


def _axlebox(*args: str) -> list[str]:
    return [sys.executable, "-m", "axlebox", *args]


def _logs(name: str) -> Path:
    rides, duration = CASES[name]
    logs = OUT / f"logs-{name}"
    if len(list(logs.glob("*.mcap"))) != rides:
        shutil.rmtree(logs, ignore_errors=True)
        cmd = ["simulate", "--out", str(logs), "--rides", str(rides), "--duration", f"{duration:g}"]
        subprocess.run(_axlebox(*cmd, "--speed-kmh", "60", "--seed", "3", "-q"), check=True)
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


def _rss(pids: list[int]) -> int:
    total = 0
    for pid in pids:
        try:
            with open(f"/proc/{pid}/statm", "rb") as f:
                total += int(f.read().split()[1]) * PAGE
        except (OSError, IndexError, ValueError):
            pass
    return total


def measure(cmd: list[str]) -> dict[str, float]:
    """Run ``cmd``; CPU of it and every descendant, its wall time and the peak summed RSS."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd)
    peak = 0
    me = os.getpid()
    while proc.poll() is None:
        peak = max(peak, _rss(_descendants(me)))
        time.sleep(0.02)
    wall = time.perf_counter() - t0
    while True:  # orphans (the forkserver) reparented to this subreaper: wait for them too
        left = _descendants(me)
        if not left:
            break
        peak = max(peak, _rss(left))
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
    }


def run_case(name: str, model: Path, workers: int, keep: bool) -> dict[str, Any]:
    rides, duration = CASES[name]
    logs = _logs(name)
    out = OUT / f"run-{name}"
    shutil.rmtree(out, ignore_errors=True)
    cmd = ["batch", str(logs), "--model", str(model), "--out", str(out)]
    got = measure(_axlebox(*cmd, "--workers", str(workers), "-q"))
    report = json.loads((out / "report.json").read_text())
    ride_h = rides * duration / 3600
    got.update(
        case=name,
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default="10s,10min,1h")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--keep", action="store_true", help="keep the batch outputs")
    args = parser.parse_args()
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0) != 0:
        raise SystemExit("prctl(PR_SET_CHILD_SUBREAPER) failed: CPU of orphans would be lost")
    OUT.mkdir(parents=True, exist_ok=True)
    model = _model()
    rows = [run_case(c, model, args.workers, args.keep) for c in args.cases.split(",")]
    (OUT / "results.json").write_text(json.dumps(rows, indent=2))
    print(
        f"\n{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {platform.platform()}, "
        f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}\n"
    )
    stages = ("ingest", "reconstruct", "write", "export")
    print(
        "| case | rides × s | wall s | CPU s, all processes | **core-s / ride-hour** | "
        "in stages | peak RSS, all processes | " + " | ".join(stages) + " |"
    )
    print("|---|---|---:|---:|---:|---:|---:|" + "---:|" * len(stages))
    for r in rows:
        per = [r["stage_s"].get(s, 0.0) / r["rides"] for s in stages]
        print(
            f"| {r['case']} | {r['rides']} × {r['duration_s']:g} | {r['wall_s']:.1f} | "
            f"{r['cpu_s']:.1f} | **{r['core_s_per_ride_hour']:.1f}** | "
            f"{r['stage_core_s_per_ride_hour']:.1f} | {r['peak_rss_mb']:.0f} MB | "
            + " | ".join(f"{p:.3f}" for p in per)
            + " |"
        )
    print("\nstage columns: worker seconds per ride")


if __name__ == "__main__":
    main()

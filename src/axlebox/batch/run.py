"""Run a batch: discover, plan against the manifest, map :func:`.process_ride`, report.

Engines: a process pool on this machine (:class:`concurrent.futures.ProcessPoolExecutor`, the
default), or an existing Dask distributed cluster (``scheduler="tcp://host:8786"``, Dask being
the optional extra ``axlebox[dask]``). Both run the same function on the same tasks, so the
outputs are the same, file for file.

A worker process that dies (killed, out of memory, a crash in compiled code) breaks the
process pool: the pool is rebuilt and the rides that were in flight are retried, alone in the
end, so only the ride that kills its worker ``1 + retries`` times is recorded as failed
(:func:`_pool_results`). Workers die with the batch, even one killed with ``kill -9``
(:func:`_die_with`). On Dask, the scheduler reschedules the tasks of a
lost worker itself (``distributed.scheduler.allowed-failures``); a task it gives up on
(``KilledWorker``) is recorded as failed, and ``retries`` is passed on to ``Client.submit``.
Dask's workers are the cluster's, not the batch's children: a killed batch is a lost client,
whose pending tasks the scheduler drops.
"""

from __future__ import annotations

import contextlib
import fcntl
import multiprocessing
import os
import select
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import AbstractContextManager
from dataclasses import replace
from datetime import UTC, datetime
from os import PathLike
from pathlib import Path
from typing import Any, TypeVar

from axlebox import __version__
from axlebox.batch.discover import RideFile, discover
from axlebox.batch.errors import BatchError
from axlebox.batch.manifest import MANIFEST_NAME, Manifest, ManifestEntry, ride_key
from axlebox.batch.memory import WORKER_BASE, available_memory, ride_memory
from axlebox.batch.report import BatchReport, write_html, write_report
from axlebox.batch.work import (
    DATASETS_DIR,
    RIDES_DIR,
    VIZ_DIR,
    RideResult,
    RideTask,
    check_model,
    failed_result,
    one_line,
    process_ride,
    update_passes,
)
from axlebox.errors import InputError
from axlebox.ingest.options import IngestOptions
from axlebox.paths import check_not_inputs, clash_names, output_path

T = TypeVar("T")

__all__ = ["REPORT_HTML_NAME", "REPORT_NAME", "run_batch"]

REPORT_NAME = "report.json"
REPORT_HTML_NAME = "report.html"
LOCK_NAME = ".axlebox-batch.lock"

Progress = Callable[[int], AbstractContextManager[Callable[[str], None]]]


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


@contextlib.contextmanager
def _locked(out: Path) -> Iterator[None]:
    """One batch per output directory (an flock: released by the kernel if we are killed)."""
    try:
        fh = open(out / LOCK_NAME, "a")  # noqa: SIM115 (held for the whole run, closed below)
    except OSError as err:
        raise BatchError(f"{out}: cannot write to the output directory: {err}") from err
    with fh:
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise BatchError(f"{out}: another batch is running on this directory") from None
        yield


def _check_tree(out: Path) -> None:
    """The batch's own entries of ``out`` must not be symbolic links (the rule of every writer,
    :func:`axlebox.paths.output_path`; deeper links fail the ride that meets them)."""
    names = (RIDES_DIR, DATASETS_DIR, VIZ_DIR, MANIFEST_NAME, REPORT_NAME, REPORT_HTML_NAME)
    for name in (*names, LOCK_NAME):
        try:
            output_path(out, name)
        except InputError as err:
            raise BatchError(str(err)) from None


def _check_inputs(out: Path, tasks: Sequence[RideTask], inputs: Sequence[Path]) -> None:
    """No output of the batch over one of its inputs (:func:`axlebox.paths.check_not_inputs`;
    the datasets' files are checked by the export, per ride)."""
    outputs = [out / MANIFEST_NAME, out / REPORT_NAME, out / REPORT_HTML_NAME]
    for t in tasks:
        if not t.export:
            outputs.append(out / RIDES_DIR / f"{t.name}.parquet")
        if t.viz:
            outputs.append(out / VIZ_DIR / f"{t.name}.rrd")
    try:
        check_not_inputs(outputs, inputs)
    except InputError as err:
        raise BatchError(str(err)) from None


def _sweep_temporaries(out: Path) -> int:
    """Remove ``.<name>.<hex>.tmp`` files a killed run left behind (atomic writes in flight)."""
    n = 0
    for sub in (RIDES_DIR, DATASETS_DIR, VIZ_DIR, "."):
        base = out / sub
        if not base.is_dir():
            continue
        found = base.glob("*.tmp") if sub == "." else base.rglob(".*.tmp")
        for p in found:
            if p.name.startswith(".") and p.is_file():
                with contextlib.suppress(FileNotFoundError):
                    p.unlink()
                    n += 1
    return n


def _names(
    rides: Sequence[RideFile], earlier: Iterable[ManifestEntry]
) -> tuple[list[tuple[RideFile, str]], list[str]]:
    """Output names, keyed by content and stable across runs into one output directory.

    A ride is named ``vehicle=<v>/date=<d>/<ride id>``. A (vehicle, ride id) belongs to the
    first source that had it — in the manifest (``earlier``: every run before), then in path
    order — whatever its date (the datasets keep one file per vehicle and ride id). A source
    that had a name before keeps it while its ride id is the same (so does another copy of the
    same content); any other source whose ride id is taken gets ``<ride id>-<8 hex digits of
    its SHA-256>`` (more should that be taken too), and a warning line (returned for the
    report's notes). Different sources never share an output path.
    """
    owner: dict[tuple[str, str], str] = {}  # (vehicle, ride id) → the source that has it
    given: dict[tuple[str, str], str] = {}  # (vehicle, source path or sha256) → its ride id

    def claim(vehicle: str, ride_id: str, source: str, sha256: str) -> None:
        owner.setdefault((vehicle, ride_id), source)
        given.setdefault((vehicle, source), ride_id)
        given.setdefault((vehicle, sha256), ride_id)

    for e in earlier:
        parts = e.name.split("/")
        if len(parts) == 3 and parts[0].startswith("vehicle="):
            claim(parts[0].removeprefix("vehicle="), parts[2], e.source, e.sha256)
    named, warned = [], []
    for r in rides:
        source = str(r.path)
        ride_id = given.get((r.vehicle, source)) or given.get((r.vehicle, r.sha256))
        if ride_id is not None and not (
            ride_id == r.ride_id or ride_id.startswith(r.ride_id + "-")
        ):
            ride_id = None  # the log's ride id changed since: a new claim
        if ride_id is None:
            free = clash_names(r.ride_id, r.sha256)
            ride_id = r.ride_id
            while (r.vehicle, ride_id) in owner:
                ride_id = next(free, f"{r.ride_id}-{r.sha256}")
                if ride_id.endswith(r.sha256):
                    break
            if ride_id != r.ride_id:
                warned.append(
                    f"{source}: ride id {r.ride_id} of vehicle {r.vehicle} is taken by "
                    f"{owner[(r.vehicle, r.ride_id)]} (other content); its outputs are named "
                    f"{ride_id}"
                )
        claim(r.vehicle, ride_id, source, r.sha256)
        named.append((r, f"vehicle={r.vehicle}/date={r.date}/{ride_id}"))
    return named, warned


#: One thread per worker for the numeric libraries' own pools: the batch runs one ride per core,
#: and BLAS threads spinning beside other workers cost more than they give (as Dask's nanny
#: does by default). Set while the batch runs, unless already set.
ONE_THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")


@contextlib.contextmanager
def _one_thread_env() -> Iterator[None]:
    added = [k for k in ONE_THREAD_ENV if k not in os.environ]
    os.environ.update(dict.fromkeys(added, "1"))
    try:
        yield
    finally:
        for k in added:
            os.environ.pop(k, None)


def _die_with(pid: int) -> None:
    """Pool-worker initializer: end this worker as soon as process ``pid`` (the batch) is gone,
    even when it was killed with ``kill -9``.

    The workers are forked by the forkserver, not by the batch, and each holds the pipes that
    would tell them (and the forkserver's own "alive" pipe): without this, a killed batch leaves
    its forkserver and workers running, orphaned, for as long as their rides take or forever.
    A watcher thread waits on a pidfd of the batch (Linux; elsewhere it polls once a second) and
    exits the process; the forkserver then sees its last client go and exits too.
    """
    try:
        fd: int | None = os.pidfd_open(pid)
    except ProcessLookupError:  # already gone
        os._exit(1)
    except (AttributeError, OSError):  # no pidfd here: poll
        fd = None
    threading.Thread(
        target=_watch, args=(pid, fd), name="axlebox-die-with-batch", daemon=True
    ).start()


def _watch(pid: int, fd: int | None) -> None:
    if fd is not None:
        select.select([fd], [], [])  # readable once the process has exited
    else:
        while True:
            time.sleep(1.0)
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                break
            except PermissionError:
                continue
    os._exit(1)


#: What the forkserver imports once for every worker: the modules of each stage (not only the
#: packages, which import their names on first use), and pandas, which pyarrow imports at a
#: worker's first Arrow array when it is installed (0.25 s; skipped where it is not)
_PRELOAD = [
    "axlebox.batch.work",
    "axlebox.ingest.ride",
    "axlebox.process.modelfile",
    "axlebox.process.reconstruct",
    "axlebox.export.write",
    "pandas",
]


def _forkserver() -> Any:
    """The context of every pool of the batch: workers forked by a forkserver that imported
    the stages once (no fork of the batch process, which may run threads)."""
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(_PRELOAD)
    return ctx


def _in_worker(fn: Callable[..., T], *args: Any) -> T:
    """``fn(*args)`` in a worker of the batch's forkserver, its exceptions raised here: the
    batch process checks the model and updates the pass tables without importing the
    numerics the forkserver has imported anyway."""
    with _one_thread_env(), _pool(1, _forkserver()) as pool:
        try:
            return pool.submit(fn, *args).result()
        except BrokenProcessPool as err:
            raise BatchError(f"a batch worker died running {fn.__name__}") from err


def _pool(workers: int, ctx: Any) -> ProcessPoolExecutor:
    """The one way the batch makes a process pool: its workers die with the batch."""
    return ProcessPoolExecutor(
        max_workers=workers, mp_context=ctx, initializer=_die_with, initargs=(os.getpid(),)
    )


def _pool_results(
    tasks: Sequence[RideTask],
    workers: int,
    retries: int,
    work: Callable[[RideTask], RideResult] = process_ride,
    *,
    needs: Sequence[int] | None = None,
    budget: int | None = None,
) -> Iterator[RideResult]:
    """Results in completion order, surviving workers that die.

    A dead worker breaks the whole pool and every unfinished future with it, so the culprit is
    found in steps: after the first break the pool is rebuilt and fed at most ``workers`` rides
    at a time; after a break there, each ride that was in flight is run alone in a pool of its
    own, up to ``1 + retries`` times, and only a ride that kills its worker every time is
    recorded as failed (``WorkerLost``). Rides that merely shared a pool with it are done.

    With ``needs`` (each task's estimated peak bytes, :func:`.ride_memory`) and ``budget``,
    rides are given to the pool one per free worker, and a ride starts only when its need and
    those of the rides in flight fit in the budget, or when none is in flight; rides start in
    their order (a large one is not overtaken for ever).
    """
    need = list(needs) if needs is not None else [0] * len(tasks)
    with _one_thread_env():  # the forkserver, and so every worker, starts with it
        yield from _pool_steps(tasks, workers, retries, work, need, budget)


def _pool_steps(
    tasks: Sequence[RideTask],
    workers: int,
    retries: int,
    work: Callable[[RideTask], RideResult],
    need: Sequence[int],
    budget: int | None,
) -> Iterator[RideResult]:
    ctx = _forkserver()
    todo = deque(range(len(tasks)))
    # everything queued until the first break; under a budget, only what runs
    window = len(tasks) if budget is None else workers
    suspects: list[int] = []
    while todo:
        with _pool(workers, ctx) as pool:
            inflight: dict[Future[RideResult], int] = {}
            hit: list[int] = []
            while (todo or inflight) and not hit:
                while todo and len(inflight) < window:
                    if (
                        budget is not None
                        and inflight
                        and (sum(need[j] for j in inflight.values()) + need[todo[0]] > budget)
                    ):
                        break
                    i = todo.popleft()
                    inflight[pool.submit(work, tasks[i])] = i
                done, _ = wait(inflight, return_when=FIRST_COMPLETED)
                for fut in done:
                    i = inflight.pop(fut)
                    try:
                        yield fut.result()
                    except BrokenProcessPool:
                        hit.append(i)
            hit = sorted([*hit, *inflight.values()])
        if window > workers:  # who was running is unknown: start again, fewer at a time
            todo.extendleft(reversed(hit))
            window = workers
        else:
            suspects.extend(hit)
    for i in sorted(suspects):
        yield _alone(tasks[i], retries, ctx, work)


def _alone(
    task: RideTask, retries: int, ctx: Any, work: Callable[[RideTask], RideResult]
) -> RideResult:
    """Run one ride in a pool of its own, up to ``1 + retries`` times."""
    for _ in range(retries + 1):
        with _pool(1, ctx) as pool:
            try:
                return pool.submit(work, task).result()
            except BrokenProcessPool:
                continue
    return failed_result(
        task,
        f"WorkerLost: the worker process died {retries + 1} times running this ride alone "
        "(killed, out of memory or crashed)",
    )


def _dask_client(address: str, timeout_s: float) -> Any:
    """A client of the scheduler at ``address`` (Dask imported only here)."""
    try:
        from distributed import Client
    except ImportError as err:
        raise BatchError(
            "--scheduler needs Dask: pip install 'axlebox[dask]' (dask[distributed])"
        ) from err
    try:
        return Client(address, timeout=f"{timeout_s}s", set_as_default=False)
    except (OSError, TimeoutError, ValueError) as err:
        raise BatchError(f"cannot reach the Dask scheduler at {address}: {one_line(err)}") from err


def _dask_results(
    tasks: Sequence[RideTask],
    client: Any,
    retries: int,
    work: Callable[[RideTask], RideResult] = process_ride,
) -> Iterator[RideResult]:
    """Results in completion order from the cluster; a ride the scheduler gave up on (its
    workers died ``distributed.scheduler.allowed-failures`` times) is a failed result."""
    from distributed import as_completed

    futures = {
        client.submit(work, t, key=f"axlebox-ride-{t.key[:16]}-{i}", pure=False, retries=retries): t
        for i, t in enumerate(tasks)
    }
    for fut in as_completed(list(futures), loop=client.loop):
        task = futures[fut]
        try:
            yield fut.result()
        except Exception as err:  # KilledWorker, or the task could not run at all
            yield failed_result(task, f"WorkerLost: {one_line(err)}")
        finally:
            fut.release()


def _memory_plan(
    tasks: Sequence[RideTask],
    stat: Mapping[str, RideFile],
    workers: int,
    max_memory_gb: float | None,
    notes: list[str],
) -> tuple[list[int] | None, int | None]:
    """Each ride's estimated worker peak and what the rides in flight may take together: the
    budget less the batch process's and the forkserver's :data:`.WORKER_BASE`; ``(None,
    None)`` where ``workers`` of the largest rides fit (then the pool is fed as before)."""
    budget = int(max_memory_gb * 1e9) if max_memory_gb is not None else available_memory()
    if budget is None or not tasks:
        return None, None
    room = budget - 2 * WORKER_BASE
    needs = [ride_memory(t.source, stat[t.source].size) for t in tasks]
    if sum(sorted(needs, reverse=True)[:workers]) <= room:
        return None, None
    alone = sum(1 for n in needs if n > room)
    notes.append(
        f"memory: rides wait for room so that the batch fits in {budget / 1e9:.1f} GB "
        f"(largest ride ~{max(needs) / 1e9:.1f} GB on its worker)"
        + (f"; {alone} larger than that run alone" if alone else "")
    )
    return needs, room


def _effective_config(
    *,
    logs: Iterable[str | PathLike[str]],
    thresholds: Mapping[str, Mapping[str, float | None]],
    ingest: IngestOptions,
    mapping_sha256: str | None,
    config_file: str | PathLike[str] | None,
    **values: Any,
) -> dict[str, Any]:
    """What the batch ran with, JSON-ready, paths absolute (for ``report.json``)."""
    from axlebox.export.thresholds import DEFAULT_THRESHOLDS

    limits = {
        b: {"std_m": th.std_m, "mean_to_peak_m": th.mean_to_peak_m}
        for b, th in DEFAULT_THRESHOLDS.items()
    }
    limits.update({b: dict(lim) for b, lim in thresholds.items()})
    return {
        "config_file": None if config_file is None else str(Path(config_file).resolve()),
        "logs": [os.path.abspath(os.fspath(x)) for x in logs],
        **{k: str(v) if isinstance(v, Path) else v for k, v in values.items()},
        "thresholds": limits,
        "ingest": {**ingest.to_dict(), "mapping_sha256": mapping_sha256},
    }


def run_batch(
    logs: Iterable[str | PathLike[str]],
    model: str | PathLike[str] | Sequence[str | PathLike[str]],
    out_dir: str | PathLike[str],
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    viz: bool = False,
    viz_connect: str | None = None,
    export: bool = True,
    segment_m: float = 200.0,
    retries: int = 2,
    verify: bool = False,
    connect_timeout_s: float = 30.0,
    progress: Progress | None = None,
    ingest: IngestOptions | None = None,
    thresholds: Mapping[str, Mapping[str, float | None]] | None = None,
    max_memory_gb: float | None = None,
    config_file: str | PathLike[str] | None = None,
) -> BatchReport:
    """Run the nightly batch over ``logs`` with ``model``; outputs, manifest and report in
    ``out_dir``.

    Parameters
    ----------
    logs : iterable of path-like or str
        Files, directories (recursive) and globs of ``.mcap`` ride logs.
    model : path-like, or a sequence of them
        Model file from ``axlebox fit``; or several (one per build or load state, e.g. an
        empty and a loaded wagon), each ride reconstructed by the first whose identification
        domain holds it, else by the first (:func:`axlebox.process.reconstruct.choose_model`;
        ``RideResult.model_sha256`` says which).
    out_dir : path-like
        Output directory (created): ``datasets/``, ``viz/``, ``manifest.jsonl``,
        ``report.json`` and ``report.html``; ``rides/`` only with ``export=False``
        (:mod:`axlebox.batch.work`,
        :mod:`axlebox.batch.html`).
    workers : int, optional
        Worker processes of the local pool (default: the CPU count). Ignored with ``scheduler``.
    scheduler : str, optional
        Address of an existing Dask scheduler: run there instead of on a local pool.
        ``out_dir``, ``model`` and the logs must be at the same paths on the workers.
    viz : bool
        Also write a Rerun recording per ride.
    viz_connect : str, optional
        Also stream each ride's recording, as it is done, to the Rerun viewer or server at
        this gRPC URL (``rerun+http://host:port/proxy``; implies ``viz``). Checked before
        any ride starts; the workers stream, so on a cluster the URL must be reachable from
        them. A viewer that fails later is a warning of the rides it missed.
    export : bool
        Export to the analysts' datasets (default).
    segment_m : float
        Track-segment length of the export.
    retries : int
        Retries of a ride whose worker was lost.
    verify : bool
        Hash every log, instead of trusting the manifest's hash of a log whose size and
        modification time are unchanged (:func:`.discover`: logs changed in place with their
        mtime set back are found only so).
    connect_timeout_s : float
        How long to try to reach the Dask scheduler.
    progress : callable, optional
        ``progress(total)`` returns a context manager giving ``advance(item)``; called once with
        the number of rides to process, ``advance`` once per ride done.
    ingest : IngestOptions, optional
        How each log is read (mapping file, grid rate, time source, gaps, strictness, required
        topics); default the built-in rules. The mapping file is checked before any ride and
        must be at the same path on every worker.
    thresholds : mapping, optional
        Exceedance limits of the export per band, ``{"D1": {"std_m": …, "mean_to_peak_m":
        …}}`` (a limit left out is not flagged); bands not given keep the defaults.
    max_memory_gb : float, optional
        Memory the batch may take on this machine, GB: its own process, the forkserver and
        the workers of the rides in flight (default: 80 % of what is available when the batch
        starts, :func:`.available_memory`). A ride is held whole on its worker (~60 bytes per
        message, :func:`.ride_memory`): when the estimates of ``workers`` rides would not fit,
        rides go to the pool one per free worker, each waiting for room (free workers may
        idle meanwhile), and one larger than the budget runs alone. Ignored with
        ``scheduler`` (Dask's workers have their own memory limits).
    config_file : path-like, optional
        The configuration file these options came from (recorded in the report).

    Returns
    -------
    BatchReport
        Also written to ``out_dir/report.json`` and, as a page to look at, ``report.html``.
        Failed rides are in the report, not raised.

    Raises
    ------
    BatchError
        When the batch itself cannot run: no logs, unusable output directory, another batch on
        it, Dask missing or the scheduler unreachable, the dataset-level export step failing.
    axlebox.errors.ConfigError
        If the model file or the mapping file is missing or invalid, or a threshold is.
    """
    from axlebox.batch.config import thresholds_from_dict
    from axlebox.ingest import file_sha256

    if workers is not None and workers < 1:
        raise BatchError(f"workers must be at least 1, got {workers}")
    if max_memory_gb is not None and not 0 < max_memory_gb <= 1e6:
        raise BatchError(f"max_memory_gb must be a number of GB in (0, 1e6], got {max_memory_gb!r}")
    if retries < 0:
        raise BatchError(f"retries must be at least 0, got {retries}")
    if viz_connect is not None:
        from axlebox.viz import ViewerError, check_viewer

        try:
            check_viewer(viz_connect)
        except ViewerError as err:
            raise BatchError(f"cannot stream the recordings: {err}") from None
        viz = True
    t0 = time.perf_counter()
    started = _now()
    logs = list(logs)  # read twice: for the report and by the discovery
    out = Path(out_dir).resolve()
    model_paths = [
        Path(m).resolve() for m in ([model] if isinstance(model, str | PathLike) else model)
    ]
    if not model_paths or len(set(model_paths)) < len(model_paths):
        raise BatchError(f"give one model file or several different ones, got {model!r}")
    # ConfigError: no ride started
    model_shas = [_in_worker(check_model, str(p)) for p in model_paths]
    model_path, model_sha256 = model_paths[0], "+".join(model_shas)  # one model: its hash
    reading = ingest if ingest is not None else IngestOptions()
    if not isinstance(reading, IngestOptions):
        raise InputError(f"ingest must be IngestOptions, got {type(reading).__name__}")
    mapping_sha256 = None
    if reading.mapping is not None:
        mapping_path = Path(reading.mapping).resolve()
        reading = reading.replace(mapping=mapping_path)
        reading.rules()  # a bad mapping file stops the batch before any ride
        mapping_sha256 = file_sha256(mapping_path)
    limits = thresholds_from_dict(thresholds or {}, where="thresholds")
    bands = tuple((b, lim["std_m"], lim["mean_to_peak_m"]) for b, lim in sorted(limits.items()))
    notes: list[str] = []
    n_workers = workers or os.cpu_count() or 1
    engine = f"dask {scheduler}" if scheduler else f"process pool, {n_workers} workers"
    options: dict[str, Any] = {"export": export, "viz": viz, "segment_m": float(segment_m)}
    if not reading.is_default:  # keys of runs with the default reading stay what they were
        options["ingest"] = {**reading.to_dict(), "mapping": mapping_sha256}
    if bands:
        options["thresholds"] = [list(b) for b in bands]
    config = _effective_config(
        logs=logs,
        model=[str(p) for p in model_paths] if len(model_paths) > 1 else model_path,
        out=out,
        workers=None if scheduler else n_workers,
        max_memory_gb=None if scheduler else max_memory_gb,
        scheduler=scheduler,
        viz=viz,
        viz_connect=viz_connect,
        verify=verify,
        export=export,
        segment_m=float(segment_m),
        thresholds=limits,
        ingest=reading,
        mapping_sha256=mapping_sha256,
        config_file=config_file,
    )
    failure: BatchError | None = None
    with contextlib.ExitStack() as stack:
        client = (
            stack.enter_context(_dask_client(scheduler, connect_timeout_s)) if scheduler else None
        )
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise BatchError(f"cannot create the output directory {out}: {err}") from err
        _check_tree(out)
        stack.enter_context(_locked(out))
        swept = _sweep_temporaries(out)
        if swept:
            notes.append(f"removed {swept} temporary files left by an interrupted run")
        manifest = Manifest(out)
        rides, unreadable = discover(logs, hash_cache=manifest.hash_cache(), verify=verify)
        if verify:
            notes.append(f"verify: hashed all {len(rides)} logs")
        named, collisions = _names(rides, manifest.entries.values())
        notes.extend(collisions)
        tasks, skipped, planned = [], [], set()
        for ride, name in named:
            key = ride_key(ride.sha256, model_sha256, __version__, options)
            if manifest.done(key) is not None or key in planned:  # done, or a second copy
                skipped.append(str(ride.path))
                continue
            planned.add(key)
            tasks.append(
                RideTask(
                    source=str(ride.path),
                    sha256=ride.sha256,
                    key=key,
                    vehicle=ride.vehicle,
                    date=ride.date,
                    ride_id=name.rsplit("/", 1)[-1],
                    name=name,
                    out_dir=str(out),
                    model_path=str(model_path),
                    model_sha256=model_shas[0],
                    alternatives=tuple(
                        (str(p), s) for p, s in zip(model_paths[1:], model_shas[1:], strict=True)
                    ),
                    export=export,
                    viz=viz,
                    segment_m=float(segment_m),
                    viz_connect=viz_connect,
                    ingest=reading,
                    mapping_sha256=mapping_sha256,
                    thresholds=bands,
                )
            )
        inputs = [*(r.path for r in rides), *(u.path for u in unreadable)]
        if reading.mapping is not None:
            inputs.append(reading.mapping)
        _check_inputs(out, tasks, [*inputs, *model_paths])
        with manifest.open(redo=planned):
            stat = {str(r.path): r for r in rides}
            results: list[RideResult] = [
                RideResult("", str(u.path), "", "failed", error=f"OSError: {u.error}")
                for u in unreadable
            ]
            progress_cm = progress(len(tasks)) if progress else contextlib.nullcontext(None)
            with progress_cm as advance:
                n_pool = min(n_workers, max(1, len(tasks)))
                needs, budget = (
                    _memory_plan(tasks, stat, n_pool, max_memory_gb, notes)
                    if client is None
                    else (None, None)
                )
                if needs is not None:  # idle workers must not keep a ride's memory
                    tasks = [replace(t, hand_back=True) for t in tasks]
                stream = (
                    _dask_results(tasks, client, retries)
                    if client is not None
                    else _pool_results(tasks, n_pool, retries, needs=needs, budget=budget)
                )
                for res in stream if tasks else ():
                    ride = stat[res.source]
                    manifest.record(
                        ManifestEntry(
                            key=res.key,
                            source=res.source,
                            sha256=ride.sha256,
                            size=ride.size,
                            mtime_ns=ride.mtime_ns,
                            model_sha256=model_sha256,
                            software=__version__,
                            name=res.name,
                            status=res.status,
                            outputs=res.outputs,
                            error=res.error,
                            samples=res.samples,
                            messages=res.messages,
                            finished=_now(),
                            hashed_ns=ride.hashed_ns,
                        )
                    )
                    results.append(res)
                    if advance is not None:
                        advance(Path(res.source).name + ("" if res.ok else " FAILED"))
        if viz_connect is not None:
            n_streamed = sum(1 for r in results if r.streamed_to)
            n_ok = sum(1 for r in results if r.ok)
            notes.append(f"streamed {n_streamed} of {n_ok} rides done to {viz_connect}")
        if export and (out / DATASETS_DIR / "rides").is_dir():
            t_passes = time.perf_counter()
            try:
                passes = _in_worker(update_passes, str(out / DATASETS_DIR), float(segment_m))
                notes.append(
                    f"multi-pass tables: {passes} files in {time.perf_counter() - t_passes:.1f} s"
                )
            except Exception as err:  # the rides stay done; the report says what failed
                failure = BatchError(f"updating the multi-pass tables failed: {one_line(err)}")
                failure.__cause__ = err
        report = BatchReport(
            started=started,
            finished=_now(),
            wall_s=time.perf_counter() - t0,
            out_dir=str(out),
            model=", ".join(str(p) for p in model_paths),
            model_sha256=model_sha256,
            software=__version__,
            engine=engine,
            workers=None if scheduler else n_workers,
            results=tuple(sorted(results, key=lambda r: r.source)),
            skipped=tuple(skipped),
            notes=tuple(notes),
            error=None if failure is None else str(failure),
            config=config,
        )
        try:
            write_html(report, out / REPORT_HTML_NAME)
        except Exception as err:  # the rides stay done; report.json says what failed
            if failure is None:
                failure = BatchError(f"writing {REPORT_HTML_NAME} failed: {one_line(err)}")
                failure.__cause__ = err
                report = replace(report, error=str(failure))
        write_report(report, out / REPORT_NAME)
    if failure is not None:
        raise failure
    return report

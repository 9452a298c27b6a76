"""The work of one ride: ingest → forces → reconstruct → write → export (→ viz).

:func:`process_ride` is the one function the batch maps over the files, on a process pool or a
Dask cluster alike. It never raises for a bad ride: any exception becomes a failed
:class:`RideResult` with a one-line error, so one corrupt file cannot stop the night.

Outputs (relative to the batch output directory)
------------------------------------------------
- ``datasets/…`` — the analysts' datasets, by :func:`axlebox.export.export_ride` (atomic,
  replacing earlier rows of the same ride). The ride's file in ``datasets/samples/`` is also its
  reconstruction table (the ride table with ``recon.*`` columns): :func:`axlebox.load_ride`,
  ``axlebox viz`` and ``axlebox reconstruct`` read it as one.
- ``rides/vehicle=<v>/date=<d>/<ride_id>.parquet`` — only without the export
  (``run_batch(export=False)``): the reconstruction table, written atomically.
- ``viz/vehicle=<v>/date=<d>/<ride_id>.rrd`` — with ``viz``, a Rerun recording; with
  ``viz_connect`` also streamed live to that Rerun viewer or server, by the worker that made
  it (a viewer that fails is a warning of the ride, not a failure: the file is written).

No output is written through a symbolic link inside the output directory
(:func:`axlebox.paths.output_path`, the rule of every writer): such a ride fails.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import resource
import socket
import sys
import time
import warnings
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any

from axlebox.atomic import atomic_path
from axlebox.errors import AxleboxError
from axlebox.ingest.options import IngestOptions
from axlebox.paths import output_path

_PAGE = os.sysconf("SC_PAGE_SIZE") if hasattr(os, "sysconf") else 4096

__all__ = [
    "DATASETS_DIR",
    "RIDES_DIR",
    "VIZ_DIR",
    "RideResult",
    "RideTask",
    "check_model",
    "failed_result",
    "process_ride",
    "update_passes",
]

RIDES_DIR = "rides"
DATASETS_DIR = "datasets"
VIZ_DIR = "viz"
STAGES = ("ingest", "reconstruct", "write", "export", "viz")


@dataclass(frozen=True)
class RideTask:
    """Everything :func:`process_ride` needs, small and picklable (paths as strings).

    ``name`` is the sanitised ``vehicle=<v>/date=<d>/<ride_id>`` (:class:`.RideFile`);
    ``out_dir``, ``model_path`` and the mapping file of ``ingest`` must be reachable from the
    worker (a shared filesystem on a cluster); ``mapping_sha256`` is the mapping file's hash
    when the batch started. ``thresholds``: ``(band, std_m, mean_to_peak_m)`` per band that
    differs from the export's defaults. ``alternatives``: further models ``(path, sha256)``;
    the ride goes through the first of the model and them whose identification domain holds
    it (:func:`axlebox.process.reconstruct.choose_model`). ``hand_back``: the worker gives the
    memory the ride freed back to the system after it (set where the batch's memory plan
    binds: :func:`axlebox.batch.run.run_batch`'s ``max_memory_gb``).
    """

    source: str
    sha256: str
    key: str
    vehicle: str
    date: str
    ride_id: str
    name: str
    out_dir: str
    model_path: str
    model_sha256: str
    export: bool = True
    viz: bool = False
    segment_m: float = 200.0
    viz_connect: str | None = None  # stream the recording to this Rerun gRPC URL too
    ingest: IngestOptions = field(default_factory=IngestOptions)
    mapping_sha256: str | None = None
    thresholds: tuple[tuple[str, float | None, float | None], ...] = ()
    alternatives: tuple[tuple[str, str], ...] = ()
    hand_back: bool = False  # give freed memory back after the ride (the pool's memory plan)


@dataclass(frozen=True)
class RideResult:
    """What became of one ride.

    Attributes
    ----------
    status : {"ok", "failed"}
    error : str or None
        One line: ``<ExceptionType>: <message>``.
    samples : int
        Rows of the ride table (150 Hz grid).
    messages : int
        Sensor messages decoded.
    outputs : tuple of str
        Files written, relative to the output directory.
    timings : mapping of str to float
        Seconds per stage (``ingest``, ``reconstruct``, ``write``, ``export``, ``viz``) that ran.
    warnings : tuple of str
        Warnings raised while processing (e.g. a truncated file that was still read).
    worker : str
        ``host:pid`` that did the work; ``peak_rss_mb`` its peak resident memory so far.
    streamed_to : str or None
        The Rerun viewer URL the recording was streamed to (``viz_connect``), if it was.
    model_sha256 : str
        The model file the ride was reconstructed with (of several: the one chosen).
    """

    key: str
    source: str
    name: str
    status: str
    error: str | None = None
    samples: int = 0
    messages: int = 0
    outputs: tuple[str, ...] = ()
    timings: Mapping[str, float] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    worker: str = ""
    peak_rss_mb: float = 0.0
    outside_domain: tuple[str, ...] = ()  # targets whose identification domain the ride leaves
    streamed_to: str | None = None
    model_sha256: str = ""

    @property
    def ok(self) -> bool:
        """True for a ride that was done."""
        return self.status == "ok"

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready form."""
        return {
            "key": self.key,
            "source": self.source,
            "name": self.name,
            "status": self.status,
            "error": self.error,
            "samples": self.samples,
            "messages": self.messages,
            "outputs": list(self.outputs),
            "timings": dict(self.timings),
            "warnings": list(self.warnings),
            "worker": self.worker,
            "peak_rss_mb": self.peak_rss_mb,
            "outside_domain": list(self.outside_domain),
            "streamed_to": self.streamed_to,
            "model_sha256": self.model_sha256,
        }


def one_line(err: BaseException) -> str:
    """``Type: first line of the message`` (long messages cut at 500 characters)."""
    text = " ".join(str(err).split()) or repr(err)
    return f"{type(err).__name__}: {text[:500]}"


def _worker() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux


def failed_result(task: RideTask, error: str, **kw: Any) -> RideResult:
    """A failed result for ``task`` (also used by the runners for lost workers)."""
    return RideResult(task.key, task.source, task.name, "failed", error=error, **kw)


_MODELS: dict[tuple[str, str], Any] = {}


def _model(path: str, sha256: str) -> Any:
    """The model file, loaded once per worker process and checked against its hash."""
    from axlebox.errors import ConfigError
    from axlebox.process.modelfile import load_model

    hit = _MODELS.get((path, sha256))
    if hit is None:
        hit = load_model(path)
        if hit.sha256 != sha256:
            raise ConfigError(f"{path}: the model file changed during the batch; rerun the batch")
        _MODELS[(path, sha256)] = hit
    return hit


_MAPPINGS: dict[tuple[str, str], Any] = {}


def _mapping(path: Path | None, sha256: str | None) -> Any:
    """The mapping file's rules, loaded once per worker process and checked against its hash
    (None: the built-in rules)."""
    from axlebox.errors import ConfigError
    from axlebox.ingest import file_sha256, load_mapping

    if path is None:
        return None
    key = (str(path), sha256 or "")
    hit = _MAPPINGS.get(key)
    if hit is None:
        if sha256 is not None and file_sha256(path) != sha256:
            raise ConfigError(f"{path}: the mapping file changed during the batch; rerun the batch")
        hit = _MAPPINGS[key] = load_mapping(path)
    return hit


def _thresholds(task: RideTask) -> Any:
    """The export's thresholds: the defaults, with the task's bands replaced."""
    if not task.thresholds:
        return None
    from axlebox.export.thresholds import DEFAULT_THRESHOLDS, Thresholds

    th = dict(DEFAULT_THRESHOLDS)
    for band, std_m, peak_m in task.thresholds:
        th[band] = Thresholds(std_m=std_m, mean_to_peak_m=peak_m)
    return th


class _Clock:
    def __init__(self) -> None:
        self.timings: dict[str, float] = {}

    @contextlib.contextmanager
    def stage(self, name: str) -> Iterator[None]:
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.timings[name] = self.timings.get(name, 0.0) + time.perf_counter() - t0


def _output(out: Path, top: str, name: str, suffix: str) -> tuple[str, Path]:
    """``(relative path, path)`` of ``<top>/<name><suffix>``, its directory created; no
    symbolic link below ``out`` (:func:`axlebox.paths.output_path`)."""
    rel, target = _path(out, top, name, suffix)
    target.parent.mkdir(parents=True, exist_ok=True)
    return rel, target


def _path(out: Path, top: str, name: str, suffix: str) -> tuple[str, Path]:
    """:func:`_output` without creating anything."""
    parts = [top, *name.split("/")]
    parts[-1] += suffix
    return "/".join(parts), output_path(out, *parts)


def _write_atomic(write: Callable[[Path], Any], out: Path) -> None:
    """Let ``write`` fill a temporary file next to ``out``, then rename it over ``out``."""
    with atomic_path(out) as tmp:
        write(tmp)


def check_model(path: str) -> str:
    """Load and check the model file; its SHA-256.

    Run in a pool worker, forked from the forkserver that has the numerics imported: the batch
    process itself never imports them (~1 s of CPU per batch).

    Raises
    ------
    ConfigError
        As :func:`axlebox.process.modelfile.load_model`.
    """
    from axlebox.process.modelfile import load_model

    return load_model(path).sha256


def update_passes(datasets_dir: str, segment_m: float) -> int:
    """:func:`axlebox.export.update_passes` of the batch's datasets (in a pool worker, as
    :func:`check_model`), for the routes whose inputs changed (``incremental``: a night's
    batch does not read again the history of a route it added no ride to); the number of
    files written."""
    from axlebox.export import update_passes as update

    return len(update(Path(datasets_dir), segment_m=segment_m, incremental=True))


def process_ride(task: RideTask) -> RideResult:
    """Ingest, reconstruct, write and export one ride; never raises for a bad ride.

    Parameters
    ----------
    task : RideTask

    Returns
    -------
    RideResult
        ``status == "ok"`` with outputs and timings, or ``"failed"`` with the one-line error
        (and the timings of the stages that ran). Outputs written before a failure stay (each
        is whole: every write is atomic); the manifest does not mark the ride done.
    """
    try:
        return _ride(task)
    finally:
        if task.hand_back:
            _hand_back_memory()


#: Resident bytes above the last hand-back at which a worker gives freed memory back
_KEEP = 64 * 2**20
_BASELINE = [0]


def _resident() -> int:
    with open("/proc/self/statm", "rb") as f:
        return int(f.read().split()[1]) * _PAGE


def _hand_back_memory() -> None:
    """Give what the rides freed back to the system once the worker holds :data:`_KEEP` more
    than after the last time. The allocators keep it otherwise: a worker idle after a 1 h ride
    held 577 MB resident, 296 MB after this (``bench/RESULTS.md``), and a binding memory plan
    counts each ride's peak from a worker that starts without it. Only then: the next large
    ride faults the pages in again (0.1–0.3 s of system time per 1 h ride), and after every
    10 s ride it would cost 1.3 ms of a 60 ms ride."""
    try:
        now = _resident()
    except OSError:  # not Linux: no /proc, and no malloc_trim either
        return
    if now - _BASELINE[0] < _KEEP:
        return
    arrow = sys.modules.get("pyarrow")
    if arrow is not None:
        arrow.default_memory_pool().release_unused()
    with contextlib.suppress(OSError, AttributeError):  # glibc; elsewhere nothing to call
        ctypes.CDLL(None).malloc_trim(0)
    _BASELINE[0] = _resident()


def _ride(task: RideTask) -> RideResult:
    """:func:`process_ride`'s work."""
    from axlebox.errors import DataError
    from axlebox.ingest import read_ride, write_ride_table
    from axlebox.process.reconstruct import choose_model, reconstruct_ride

    clock = _Clock()
    out = Path(task.out_dir)
    outputs: list[str] = []
    samples = messages = 0
    streamed: str | None = None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            model = _model(task.model_path, task.model_sha256)
            with clock.stage("ingest"):
                rules = _mapping(task.ingest.mapping, task.mapping_sha256)
                table = read_ride(task.source, **task.ingest.read_kwargs(mapping=rules))
            samples = len(table.time)
            channels = table.report.get("channels", {})
            messages = int(sum(c.get("samples", 0) for c in channels.values()))
            if table.source.get("sha256") != task.sha256:
                raise DataError(f"{task.source}: the file changed during the batch; rerun it")
            # the sanitised identity is the one every output uses (export partitions by it)
            meta = dict(table.meta)
            meta.update(vehicle=task.vehicle, ride_id=task.ride_id, batch_date=task.date)
            table = replace(table, meta=MappingProxyType(meta))
            with clock.stage("reconstruct"):
                if task.alternatives:
                    others = [_model(path, sha) for path, sha in task.alternatives]
                    model = choose_model(table, [model, *others])
                table = reconstruct_ride(table, model)
            used = str(model.sha256)
            domain = table.reconstruction.get("domain") or {}
            outside = tuple(name for name, d in domain.items() if not d["inside"])
            if not task.export:  # else the samples file is the reconstruction table
                with clock.stage("write"):
                    rel, target = _output(out, RIDES_DIR, task.name, ".parquet")
                    write_ride_table(table, target)
                    outputs.append(rel)
            else:
                from axlebox.export import export_ride

                # an earlier version's table of this ride would be stale beside the new one
                _path(out, RIDES_DIR, task.name, ".parquet")[1].unlink(missing_ok=True)
                with clock.stage("export"):
                    # the batch names clashes itself (run._names): a ride's name is its own
                    written = export_ride(
                        table,
                        out / DATASETS_DIR,
                        segment_m=task.segment_m,
                        on_conflict="replace",
                        thresholds=_thresholds(task),
                    )
                outputs.extend(Path(p).resolve().relative_to(out).as_posix() for p in written)
            if task.viz:
                from axlebox.viz import write_recording

                with clock.stage("viz"):
                    rel, target = _output(out, VIZ_DIR, task.name, ".rrd")
                    if task.viz_connect is None:
                        _write_atomic(lambda p: write_recording(table, p, model=model), target)
                    else:
                        streamed = _write_and_stream(table, model, target, task.viz_connect)
                    outputs.append(rel)
        except Exception as err:  # failure isolation: every error of one ride is its result
            return failed_result(
                task,
                one_line(err)
                if isinstance(err, AxleboxError | OSError)
                else f"internal error: {one_line(err)}",
                samples=samples,
                messages=messages,
                outputs=tuple(outputs),
                timings=dict(clock.timings),
                warnings=tuple(_warning_lines(caught)),
                worker=_worker(),
                peak_rss_mb=_peak_rss_mb(),
            )
    return RideResult(
        task.key,
        task.source,
        task.name,
        "ok",
        samples=samples,
        messages=messages,
        outputs=tuple(outputs),
        timings=dict(clock.timings),
        warnings=tuple(_warning_lines(caught)),
        worker=_worker(),
        peak_rss_mb=_peak_rss_mb(),
        outside_domain=outside,
        streamed_to=streamed,
        model_sha256=used,
    )


#: Viewer URLs that failed in this worker process: its later rides are not streamed there
#: (a viewer gone at night would otherwise cost every ride the stream timeout).
_VIEWERS_DOWN: set[str] = set()


def _write_and_stream(table: Any, model: Any, target: Path, url: str) -> str | None:
    """Write the ride's recording to ``target`` (atomically) and stream it to ``url``.

    The data and blueprint are computed once for both. A viewer that fails is a warning of
    the ride (the file is complete by then, :func:`axlebox.viz.write_recording`), and this
    worker streams no more rides to it.
    """
    from axlebox.errors import AxleboxWarning
    from axlebox.viz import ViewerError, write_recording

    if url in _VIEWERS_DOWN:
        write_recording(table, target, model=model)
        warnings.warn(
            f"not streamed to {url}: the viewer failed on an earlier ride of this worker",
            AxleboxWarning,
            stacklevel=2,
        )
        return None
    try:
        write_recording(table, target, model=model, connect=url)
    except ViewerError as err:
        if not target.is_file():
            raise
        _VIEWERS_DOWN.add(url)
        warnings.warn(f"not streamed: {err}", AxleboxWarning, stacklevel=2)
        return None
    return url


def _warning_lines(caught: list[warnings.WarningMessage] | None) -> Iterator[str]:
    for w in caught or ():
        yield f"{w.category.__name__}: {' '.join(str(w.message).split())[:500]}"

"""Writing Rerun recordings: one ``.rrd`` per ride, with its blueprint.

One function per stage: :func:`log_series` (time series, whole columns at once),
:func:`log_validity`, :func:`log_spectra`, :func:`log_diagnostics`, :func:`log_summary`;
:func:`write_recording` runs them into one explicit :class:`rerun.RecordingStream` per file
(application id ``axlebox``, recording id = ride id) and renames the finished file into
place; :func:`stream_recording` sends the same recording, blueprint and ids live to a Rerun
viewer or server (:mod:`axlebox.viz.live`); :func:`write_recordings` maps them over ride
files. The data and the blueprint are computed once for every sink.

Entity paths
------------
``/force/<place>/<axis>``, ``/irregularity/<place>/<axis>`` (series: measured,
reconstructed, truth), ``/acceleration/<place>``, ``/angular_rate/<place>``,
``/speed/vehicle`` … (series: the axes), one row per sample on the timelines ``timestamp``
(UTC) and ``distance_mm``; ``/validity/<plot>/<series>`` (state lanes, only for signals with
gaps); ``/spectra/<plot>/{psd,psd_db,coherence}/data/<role>`` (curves over frequency in Hz,
see :mod:`axlebox.viz.charts`); ``/model/<group>/<place>/<axis>/`` +
``bode/{magnitude_db,phase_deg}/data/{model,inverse,loop}``,
``pole_zero/plane/{unit_circle,axes,poles,zeros,handled_zeros,reflected_zeros,inverse_poles}``,
``residuals/{autocorrelation,bound_upper,bound_lower}`` (bar charts over lag),
``stability/data/{stable,new}``, ``summary``; ``/model/summary``; ``/ride/summary``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb

from axlebox.atomic import atomic_path
from axlebox.errors import DataError, InputError
from axlebox.ingest import RideTable
from axlebox.process.modelfile import ModelFile, load_model
from axlebox.viz.bands import with_observable_truth, with_uncertainty_band
from axlebox.viz.blueprint import DISTANCE, TIMESTAMP, build_blueprint
from axlebox.viz.charts import Curve, log_chart
from axlebox.viz.diagnostics import TargetDiagnostics, diagnose_model, model_summary
from axlebox.viz.live import check_viewer, finish_stream, parse_viewer_url
from axlebox.viz.series import (
    ROLE_COLORS,
    Plot,
    Timelines,
    parse_signal,
    plan_plots,
    timelines,
    validity_changes,
)
from axlebox.viz.spectra import SpectrumComparison, plan_spectra

__all__ = [
    "APPLICATION_ID",
    "log_diagnostics",
    "log_series",
    "log_spectra",
    "log_summary",
    "log_validity",
    "recording_id",
    "series_key",
    "stream_recording",
    "write_recording",
    "write_recordings",
]

#: Rerun application id of every axlebox recording.
APPLICATION_ID = "axlebox"
#: How long a live viewer may take, by default, to receive a whole ride.
STREAM_TIMEOUT_S = 60.0

_GAP_COLOR = (214, 39, 40)
_LOOP_COLOR = (127, 127, 127)
_BOUND_COLOR = (127, 127, 127, 110)
_STABLE_COLOR = (44, 160, 44)
_NEW_COLOR = (214, 39, 40)
_BODE_LABELS = {"model": "model G", "inverse": "inverse G*", "loop": "G·G* (0 dB: exact)"}


def recording_id(table: RideTable, fallback: str) -> str:
    """The recording id of a ride: its ride id, else ``fallback`` (e.g. the file stem)."""
    return table.ride_id or fallback


def series_key(signal: str) -> str:
    """The last entity-path part of a signal's series in its plot (role or axis)."""
    s = parse_signal(signal)
    if s.group in ("force", "irregularity"):
        return s.role
    key = s.axis or "value"
    return key if s.role == "measured" else f"{key}_{s.role}"


def _index(tl: Timelines, rows: np.ndarray | None = None) -> list[rr.TimeColumn]:
    stamp = tl.timestamp if rows is None else tl.timestamp[rows]
    cols = [rr.TimeColumn(TIMESTAMP, timestamp=stamp)]
    if tl.distance_mm is not None:
        dist = tl.distance_mm if rows is None else tl.distance_mm[rows]
        cols.append(rr.TimeColumn(DISTANCE, sequence=dist))
    return cols


def _scalar_rows(table: RideTable, signals: Sequence[str], n: int) -> rr.ComponentColumn:
    """``Scalars:scalars`` with one row of ``len(signals)`` values per sample.

    Built from one interleaved float64 buffer and explicit offsets: the same column as
    ``rr.Scalars.columns(scalars=values_2d)`` without its extra flattening copy and cumsum.
    """
    k = len(signals)
    flat = np.empty((n, k), dtype=np.float64)
    for i, s in enumerate(signals):
        flat[:, i] = table.signals[s]
    # an Arrow array of the right type is taken as is (no conversion, no copy)
    batch = rr.components.ScalarBatch(pa.array(flat.reshape(-1), type=pa.float64()))
    offsets = np.arange(0, n * k + 1, k, dtype=np.int32)
    return rr.ComponentColumn(rr.Scalars.descriptor_scalars(), batch, offsets=offsets)


def log_series(
    rec: rr.RecordingStream, table: RideTable, plots: Sequence[Plot], tl: Timelines
) -> None:
    """Each plot as one entity: static names and colours, then all its rows in one call.

    Invalid samples are sent as NaN (the viewer breaks the line there), so every plot has
    exactly ``len(table)`` rows.
    """
    index = _index(tl)
    n = len(table)
    for p in plots:
        rec.log(p.entity, rr.SeriesLines(colors=list(p.colors), names=list(p.names)), static=True)
        rec.send_columns(p.entity, indexes=index, columns=[_scalar_rows(table, p.signals, n)])


def log_validity(
    rec: rr.RecordingStream, table: RideTable, plots: Sequence[Plot], tl: Timelines
) -> int:
    """A state lane (``valid``/``gap``) per signal with gaps, at its change points only.

    Returns the number of signals with gaps.
    """
    config = rr.StateConfiguration(
        values=["valid", "gap"], labels=["valid", "gap"], colors=[ROLE_COLORS["truth"], _GAP_COLOR]
    )
    n = 0
    for p in plots:
        for s in p.signals:
            ok = np.asarray(table.valid[s], dtype=bool)
            if ok.all():
                continue
            idx, state = validity_changes(ok)
            path = f"/validity{p.entity}/{series_key(s)}"
            rec.log(path, config, static=True)
            states = np.where(state, "valid", "gap").tolist()
            rec.send_columns(
                path, indexes=_index(tl, idx), columns=rr.StateChange.columns(state=states)
            )
            n += 1
    return n


def _bars(
    rec: rr.RecordingStream,
    path: str,
    x: np.ndarray,
    y: np.ndarray,
    color: Sequence[int],
) -> None:
    width = float(np.median(np.diff(x))) if x.size > 1 else 1.0
    rec.log(
        path,
        rr.BarChart(
            np.asarray(y, np.float64),
            abscissa=np.asarray(x, np.float64),
            widths=np.full(x.size, width, np.float32),
            color=list(color),
        ),
        static=True,
    )


def log_spectra(rec: rr.RecordingStream, comparisons: Sequence[SpectrumComparison]) -> None:
    """PSD (linear, dB) per role and coherence per reference, as charts over frequency (Hz)."""
    for c in comparisons:
        roles = ("reconstructed", *c.roles)
        f = c.frequency
        for part, data, unit in (("psd", c.psd, "PSD [1/Hz]"), ("psd_db", c.psd_db, "PSD [dB]")):
            curves = [Curve(r, f, data[r], ROLE_COLORS[r]) for r in roles]
            log_chart(rec, f"{c.entity}/{part}", curves, x_label="frequency [Hz]", y_label=unit)
        curves = [
            Curve(r, f, c.coherence[r], ROLE_COLORS[r], label=f"{r} vs reconstructed")
            for r in c.roles
        ]
        log_chart(
            rec,
            f"{c.entity}/coherence",
            curves,
            x_label="frequency [Hz]",
            y_label="coherence",
            y_range=(0.0, 1.05),
        )


def _xy(z: np.ndarray) -> np.ndarray:
    z = np.asarray(z, dtype=np.complex128)
    return np.column_stack([z.real, z.imag]) if z.size else np.zeros((0, 2))


def _points(
    rec: rr.RecordingStream, path: str, z: np.ndarray, color: Sequence[int], label: str, r: float
) -> None:
    xy = _xy(z)
    if xy.shape[0] == 0:
        return
    rec.log(
        path,
        rr.Points2D(
            xy, radii=r, colors=list(color), labels=[label] * xy.shape[0], show_labels=False
        ),
        static=True,
    )


def _flip(rec: rr.RecordingStream, path: str) -> None:
    # 2D views draw y downwards; flip so that the imaginary axis / model order points up
    rec.log(path, rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)


def _log_pole_zero(rec: rr.RecordingStream, root: str, d: TargetDiagnostics) -> None:
    pz = d.pole_zero
    assert pz is not None
    plane = f"{root}/plane"
    _flip(rec, plane)
    theta = np.linspace(0.0, 2.0 * math.pi, 361)
    rec.log(
        f"{plane}/unit_circle",
        rr.LineStrips2D(
            [np.column_stack([np.cos(theta), np.sin(theta)])],
            radii=0.004,
            colors=[[160, 160, 160]],
            labels=["|z| = 1"],
        ),
        static=True,
    )
    everything = np.concatenate([pz.poles, pz.zeros, pz.handled, pz.reflected, [1.0 + 0j]])
    reach = float(max(1.2, np.max(np.abs(everything)) * 1.1))
    rec.log(
        f"{plane}/axes",
        rr.LineStrips2D(
            [[[-reach, 0.0], [reach, 0.0]], [[0.0, -reach], [0.0, reach]]],
            radii=0.002,
            colors=[[110, 110, 110]],
            labels=["Re z", "Im z"],
        ),
        static=True,
    )
    _points(rec, f"{plane}/poles", pz.poles, (214, 39, 40), "model pole ×", 0.03)
    _points(rec, f"{plane}/zeros", pz.zeros, (31, 119, 180), "model zero ○", 0.03)
    _points(
        rec,
        f"{plane}/handled_zeros",
        pz.handled,
        (255, 127, 14),
        "unstable zero (handled by the inversion)",
        0.05,
    )
    _points(
        rec,
        f"{plane}/reflected_zeros",
        pz.reflected,
        (44, 160, 44),
        "reflected zero 1/z̄ (inverse pole)",
        0.05,
    )
    _points(rec, f"{plane}/inverse_poles", pz.inverse_poles, (148, 103, 189), "inverse pole", 0.015)


def _log_stability(rec: rr.RecordingStream, root: str, d: TargetDiagnostics) -> None:
    st = d.stability
    assert st is not None
    order = st.order.astype(np.float64)
    curves = [
        Curve(name, st.frequency_hz[mask], order[mask], color, points=True, label=label)
        for name, mask, color, label in (
            ("stable", st.stable, _STABLE_COLOR, "pole persists from the previous order"),
            ("new", ~st.stable, _NEW_COLOR, "new pole"),
        )
    ]
    log_chart(
        rec,
        root,
        curves,
        x_label="natural frequency [Hz]",
        y_label="ARX order n",
        y_range=(0.0, float(order.max()) + 1.0 if order.size else 1.0),
    )


def log_diagnostics(
    rec: rr.RecordingStream,
    diagnostics: Sequence[TargetDiagnostics],
    *,
    summary: str | None = None,
) -> None:
    """Bode (dB, °), pole–zero map, residual autocorrelation, stability diagram, text."""
    if summary is not None:
        rec.log("/model/summary", rr.TextDocument(summary, media_type="text/markdown"), static=True)
    colors = {
        "model": ROLE_COLORS["measured"],
        "inverse": ROLE_COLORS["reconstructed"],
        "loop": _LOOP_COLOR,
    }
    for d in diagnostics:
        rec.log(
            f"{d.entity}/summary", rr.TextDocument(d.text, media_type="text/markdown"), static=True
        )
        if d.bode is not None:
            f = d.bode.frequency
            for part, data, unit in (
                ("magnitude_db", d.bode.magnitude_db, "|H| [dB]"),
                ("phase_deg", d.bode.phase_deg, "phase [°]"),
            ):
                curves = [Curve(k, f, data[k], c, label=_BODE_LABELS[k]) for k, c in colors.items()]
                log_chart(
                    rec, f"{d.entity}/bode/{part}", curves, x_label="frequency [Hz]", y_label=unit
                )
        if d.pole_zero is not None:
            _log_pole_zero(rec, f"{d.entity}/pole_zero", d)
        if d.residuals is not None:
            r = d.residuals
            lags = r.lags.astype(np.float64)
            _bars(
                rec,
                f"{d.entity}/residuals/autocorrelation",
                lags,
                r.autocorr,
                ROLE_COLORS["measured"],
            )
            _bars(
                rec,
                f"{d.entity}/residuals/bound_upper",
                lags,
                np.full(lags.size, r.bound),
                _BOUND_COLOR,
            )
            _bars(
                rec,
                f"{d.entity}/residuals/bound_lower",
                lags,
                np.full(lags.size, -r.bound),
                _BOUND_COLOR,
            )
        if d.stability is not None:
            _log_stability(rec, f"{d.entity}/stability", d)


def _ride_text(table: RideTable, plots: Sequence[Plot], gaps: int) -> str:
    meta = table.meta
    n = len(table)
    duration = (int(table.time[-1]) - int(table.time[0])) / 1e9 if n else 0.0
    start = np.datetime_as_string(table.time[:1].view("datetime64[ns]"), unit="ms")[0] if n else "?"
    lines = [
        f"# Ride {table.ride_id or '?'}",
        "",
        f"- vehicle **{table.vehicle or '?'}**, route {meta.get('route_id') or '?'}",
        f"- start {start} UTC, {duration:.1f} s, {n} samples at {table.rate_hz:g} Hz",
        f"- source `{meta.get('source', {}).get('name', '?')}`",
        f"- signals: {len(table.signals)} in {len(plots)} plots; {gaps} with gaps "
        "(red lanes in *Validity*)",
    ]
    dist = table.distance[np.isfinite(table.distance)]
    if dist.size:
        lines.append(f"- distance {float(dist[-1] - dist[0]):.1f} m (timeline `distance_mm`)")
    recon = meta.get("reconstruction")
    if isinstance(recon, dict):
        obs = recon.get("observable") or {}
        lines += ["", "## Reconstruction", ""]
        if obs.get("text"):
            lines.append(f"- {obs['text']}")
        lines.append(f"- model sha256 `{recon.get('model_sha256', '?')}`")
        for name, method in (recon.get("targets") or {}).items():
            lines.append(f"- `{name}`: {method}")
    partial = [
        (s, float(np.mean(table.valid[s]))) for s in table.signals if not np.all(table.valid[s])
    ]
    if partial:
        lines += ["", "## Valid fraction", "", "| signal | valid |", "|---|---|"]
        lines += [f"| {s} | {100 * f:.2f} % |" for s, f in partial]
    return "\n".join(lines)


def log_summary(rec: rr.RecordingStream, text: str) -> None:
    """The ride summary as a static Markdown document."""
    rec.log("/ride/summary", rr.TextDocument(text, media_type="text/markdown"), static=True)


def _as_model(model: ModelFile | str | PathLike[str] | None) -> ModelFile | None:
    if model is None or isinstance(model, ModelFile):
        return model
    return load_model(model)


@dataclass(frozen=True)
class _Plan:
    """Everything a recording holds, computed once for every sink (file, live viewer)."""

    table: RideTable
    timelines: Timelines
    plots: tuple[Plot, ...]
    comparisons: tuple[SpectrumComparison, ...]
    model: ModelFile | None
    diagnostics: tuple[TargetDiagnostics, ...]
    blueprint: rrb.Blueprint
    recording_id: str


def _plan(
    table: RideTable, model: ModelFile | str | PathLike[str] | None, spectra: bool, fallback: str
) -> _Plan:
    tl = timelines(table)
    table = with_uncertainty_band(with_observable_truth(table))
    mf = _as_model(model)
    plots = tuple(plan_plots(table))
    comparisons = tuple(plan_spectra(table, plots)) if spectra else ()
    diags = tuple(diagnose_model(mf, table)) if mf is not None else ()
    blueprint = build_blueprint(plots, comparisons, diags)
    return _Plan(table, tl, plots, comparisons, mf, diags, blueprint, recording_id(table, fallback))


def _log_ride(rec: rr.RecordingStream, plan: _Plan) -> None:
    """Every part of a ride into ``rec`` (its sinks attached, with the blueprint)."""
    rec.send_recording_name(plan.recording_id)
    log_series(rec, plan.table, plan.plots, plan.timelines)
    gaps = log_validity(rec, plan.table, plan.plots, plan.timelines)
    log_spectra(rec, plan.comparisons)
    if plan.model is not None:
        log_diagnostics(rec, plan.diagnostics, summary=model_summary(plan.model))
    log_summary(rec, _ride_text(plan.table, plan.plots, gaps))


def _save(plan: _Plan, out: Path) -> Path:
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise DataError(
            f"{out.parent}: cannot create the output directory ({err.strerror})"
        ) from err
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=plan.recording_id)
    with atomic_path(out) as tmp:
        try:
            rec.save(tmp, default_blueprint=plan.blueprint)
            _log_ride(rec, plan)
            rec.flush()
        finally:
            rec.disconnect()
    return out


def _stream(plan: _Plan, url: str, timeout_s: float) -> None:
    check_viewer(url)
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=plan.recording_id)
    rec.connect_grpc(url, default_blueprint=plan.blueprint)
    try:
        _log_ride(rec, plan)
    finally:
        finish_stream(rec, url, timeout_s=timeout_s)


def write_recording(
    table: RideTable,
    out_path: str | PathLike[str],
    *,
    model: ModelFile | str | PathLike[str] | None = None,
    spectra: bool = True,
    connect: str | None = None,
    timeout_s: float = STREAM_TIMEOUT_S,
) -> Path:
    """Write one ride as a Rerun recording (``.rrd``) with its blueprint.

    The file is written under a temporary name next to ``out_path`` and renamed into place
    once complete, so a reader never sees half a recording.

    Parameters
    ----------
    table : RideTable
        A ride or reconstruction table. True irregularities that have a reconstruction are
        also drawn band-passed to the ride's observable band (:mod:`axlebox.viz.bands`).
    out_path : path
        Target file (conventionally ``<ride>.rrd``); its directory is created if missing.
    model : ModelFile or path, optional
        Adds the model diagnostics (tab *Model*).
    spectra : bool
        Compute and log the spectra of reconstructed vs reference signals.
    connect : str, optional
        Also stream the recording live to the Rerun viewer or server at this gRPC URL
        (``rerun+http://host:port/proxy``), after the file is written: the same data,
        blueprint and recording id (:func:`stream_recording`).
    timeout_s : float
        With ``connect``: how long the viewer may take to receive the whole stream.

    Returns
    -------
    Path
        ``out_path``.

    Raises
    ------
    InputError
        If ``out_path`` is a directory.
    DataError
        If the table has no samples.
    ConfigError
        If ``model`` is a path that is not a model file.
    ViewerError
        With ``connect``, if the viewer cannot be reached or does not take the stream; the
        file is then complete and in place.
    """
    out = Path(out_path)
    if out.is_dir():
        raise InputError(f"{out}: is a directory; give the .rrd file to write")
    if connect is not None:
        parse_viewer_url(connect)
    plan = _plan(table, model, spectra, out.stem)
    _save(plan, out)
    if connect is not None:
        _stream(plan, connect, timeout_s)
    return out


def stream_recording(
    table: RideTable,
    url: str,
    *,
    model: ModelFile | str | PathLike[str] | None = None,
    spectra: bool = True,
    name: str = "ride",
    timeout_s: float = STREAM_TIMEOUT_S,
) -> str:
    """Stream one ride live to a Rerun viewer or server, as :func:`write_recording` writes it.

    The same entities, blueprint (sent as the default blueprint), application id and
    recording id (the ride id, else ``name``) as the file. The viewer is checked first
    (:func:`axlebox.viz.live.check_viewer`: a refused, silent or non-gRPC address is an
    error within seconds), and the end of the stream is waited for at most ``timeout_s``.

    Parameters
    ----------
    table : RideTable
    url : str
        ``rerun+http://host:port/proxy`` (``rerun+https://…``, ``rerun://…``).
    model, spectra
        As for :func:`write_recording`.
    name : str
        Recording id of a ride without a ride id (the file output uses the file stem).
    timeout_s : float
        How long the viewer may take to receive the whole stream.

    Returns
    -------
    str
        The recording id.

    Raises
    ------
    ViewerError
        If the viewer cannot be reached or does not take the stream within ``timeout_s``.
    """
    parse_viewer_url(url)
    plan = _plan(table, model, spectra, name)
    _stream(plan, url, timeout_s)
    return plan.recording_id


def write_recordings(
    paths: Iterable[str | PathLike[str]],
    out_dir: str | PathLike[str] | None,
    *,
    model_path: str | PathLike[str] | None = None,
    connect: str | None = None,
    timeout_s: float = STREAM_TIMEOUT_S,
    progress: Callable[[str], None] | None = None,
    **ingest_options: Any,
) -> list[Path]:
    """:func:`write_recording` for ride files: ``out_dir/<stem>.rrd`` each, and/or streamed.

    Parameters
    ----------
    paths : iterable of path
        Ride or reconstruction tables (``.parquet``) or ride logs (``.mcap``, ``.db3``,
        ``.bag``, rosbag2 bag directories; ingested on the fly with ``ingest_options``).
    out_dir : path or None
        Output directory (created if missing); ``None`` writes no files (with ``connect``).
    model_path : path, optional
        Model file for the diagnostics (loaded once).
    connect : str, optional
        Also stream each ride to the Rerun viewer or server at this gRPC URL, checked once
        before the first ride (:func:`stream_recording`; recording id: ride id, else the
        file stem, as in the files).
    timeout_s : float
        How long the viewer may take to receive one ride.
    progress : callable, optional
        Called with each file name when done.

    Returns
    -------
    list of Path
        The recordings written, in input order (none without ``out_dir``).

    Raises
    ------
    InputError
        Neither ``out_dir`` nor ``connect``.
    ViewerError
        The viewer cannot be reached (before any file is written) or fails during a ride.
    """
    from axlebox.ingest import load_ride

    if out_dir is None and connect is None:
        raise InputError("nothing to do: give an output directory or a viewer URL to stream to")
    if connect is not None:
        check_viewer(connect)
    model = load_model(model_path) if model_path is not None else None
    written = []
    for p in paths:
        src = Path(p)
        if not src.exists():  # a file, or a rosbag2 bag directory
            raise DataError(f"{src}: ride file not found")
        table = load_ride(src, **ingest_options)
        if out_dir is not None:
            out = Path(out_dir) / f"{src.stem}.rrd"
            written.append(
                write_recording(table, out, model=model, connect=connect, timeout_s=timeout_s)
            )
        elif connect is not None:
            stream_recording(table, connect, model=model, name=src.stem, timeout_s=timeout_s)
        if progress is not None:
            progress(src.name)
    return written

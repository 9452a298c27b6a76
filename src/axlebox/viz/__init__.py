"""axlebox.viz: Rerun recordings of rides, one ``.rrd`` per ride that opens laid out.

Public functions
----------------
- :func:`write_recording` — one ride table → ``.rrd`` (time series, validity, spectra, model
  diagnostics with a model, blueprint), written atomically.
- :func:`write_recordings` — the same over ride files (Parquet or MCAP) into a directory.
- :func:`stream_recording` — one ride live to a Rerun viewer or server (gRPC URL), with the
  same blueprint and recording id; :func:`check_viewer` and :func:`spawn_viewer`
  (:mod:`axlebox.viz.live`); :class:`ViewerError`.

Modules: ``series`` (which signals share a plot, timelines, validity), ``spectra`` (PSD and
coherence), ``diagnostics`` (Bode, pole–zero, residuals, pole stability, text), ``blueprint``
(the layout) compute; ``record`` logs. Open a recording with ``rerun ride.rrd``.
"""

from axlebox.viz.blueprint import DISTANCE, TIMESTAMP, build_blueprint
from axlebox.viz.diagnostics import TargetDiagnostics, diagnose_model, diagnose_target
from axlebox.viz.errors import ViewerError
from axlebox.viz.live import check_viewer, spawn_viewer
from axlebox.viz.record import (
    APPLICATION_ID,
    stream_recording,
    write_recording,
    write_recordings,
)
from axlebox.viz.series import Plot, Timelines, parse_signal, plan_plots, timelines
from axlebox.viz.spectra import SpectrumComparison, plan_spectra

__all__ = [
    "APPLICATION_ID",
    "DISTANCE",
    "TIMESTAMP",
    "Plot",
    "SpectrumComparison",
    "TargetDiagnostics",
    "Timelines",
    "ViewerError",
    "build_blueprint",
    "check_viewer",
    "diagnose_model",
    "diagnose_target",
    "parse_signal",
    "plan_plots",
    "plan_spectra",
    "spawn_viewer",
    "stream_recording",
    "timelines",
    "write_recording",
    "write_recordings",
]

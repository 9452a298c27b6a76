"""axlebox.batch: the nightly batch — the per-ride functions mapped over many ride logs.

Public API
----------
- :func:`run_batch` — discover, skip what is done, process the rest on a process pool or a Dask
  cluster, record each ride in the manifest, write the report.
- :func:`process_ride` with :class:`RideTask` → :class:`RideResult` — the work of one ride.
- :func:`discover`, :func:`find_logs`, :func:`ride_identity` — finding and naming the logs
  (:class:`RideFile`; ids made safe by :func:`axlebox.paths.safe_name`).
- :class:`Manifest`, :class:`ManifestEntry`, :func:`ride_key` — resumability.
- :class:`BatchReport` — what a run did (``report.json``; ``report.html`` by
  :func:`write_html`); :class:`BatchError` — the batch itself failed.
- :func:`load_batch_config` → :class:`BatchConfig` — the configuration file.

Modules: ``discover``, ``manifest``, ``work``, ``run``, ``report``, ``html``, ``config``,
``errors``.
"""

from axlebox.batch.config import BatchConfig, load_batch_config
from axlebox.batch.discover import RideFile, discover, find_logs, ride_identity
from axlebox.batch.errors import BatchError
from axlebox.batch.manifest import MANIFEST_NAME, Manifest, ManifestEntry, ride_key
from axlebox.batch.report import BatchReport, write_html, write_report
from axlebox.batch.run import REPORT_HTML_NAME, REPORT_NAME, run_batch
from axlebox.batch.work import RideResult, RideTask, process_ride

__all__ = [
    "MANIFEST_NAME",
    "REPORT_HTML_NAME",
    "REPORT_NAME",
    "BatchConfig",
    "BatchError",
    "BatchReport",
    "Manifest",
    "ManifestEntry",
    "RideFile",
    "RideResult",
    "RideTask",
    "discover",
    "find_logs",
    "load_batch_config",
    "process_ride",
    "ride_identity",
    "ride_key",
    "run_batch",
    "write_html",
    "write_report",
]

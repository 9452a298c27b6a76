"""axlebox: wheel-rail contact forces and rail irregularities from axle-box accelerations.

The main entry points, one per stage (each a library of pure functions; the command line and
the batch are thin layers over them)::

    import axlebox

    tables = axlebox.load_rides(paths)           # MCAP logs or ride tables, forces from strain
    model = axlebox.fit(tables, ["ws1_left.force.z", "truth.ws1_left.irr.z"])
    axlebox.save_model(model, "model.json")
    recon = axlebox.reconstruct(tables[0], model)
    axlebox.export_ride(recon, "dataset")        # Parquet datasets for analysts
    axlebox.write_recording(recon, "ride.rrd", model=model)
    axlebox.run_batch(paths, "model.json", "night")

=====================  ========================================================================
``read_ride``          one MCAP log → :class:`~axlebox.ingest.RideTable`
                       (:func:`axlebox.ingest.read_ride`)
``load_ride``          a ride table (Parquet) or an MCAP log (:func:`axlebox.ingest.load_ride`)
``load_rides``         several, with the measured forces derived from strain
                       (:func:`axlebox.process.pipeline.load_rides`)
``fit``                identify, cross-validate, select, invert → a model
                       (:func:`axlebox.process.fit.fit_targets`)
``save_model``,        the JSON model file (:mod:`axlebox.process.modelfile`)
``load_model``
``reconstruct``        one ride's forces and irregularities from its accelerations
                       (:func:`axlebox.process.reconstruct.reconstruct_ride`)
``score_ride``         Pearson and fit of each reconstruction against its reference
``export_ride``        one ride into the datasets (:func:`axlebox.export.export_ride`)
``write_recording``    one ride as a Rerun recording (:func:`axlebox.viz.write_recording`)
``run_batch``          the nightly batch (:func:`axlebox.batch.run_batch`)
=====================  ========================================================================

They are imported on first use: ``import axlebox`` (and ``axlebox --help``) stays fast.
Stages: ``axlebox.sim`` (simulated rides), ``axlebox.ingest``, ``axlebox.process``,
``axlebox.export``, ``axlebox.viz``, ``axlebox.batch``.
"""

from axlebox.lazy import lazy_exports

#: The package version (hatch reads it from here; no importlib.metadata at start-up, ~40 ms).
__version__ = "0.1.0"

#: public name → (module, attribute)
_ENTRY_POINTS = {
    "read_ride": ("axlebox.ingest", "read_ride"),
    "load_ride": ("axlebox.ingest", "load_ride"),
    "load_rides": ("axlebox.process.pipeline", "load_rides"),
    "fit": ("axlebox.process.fit", "fit_targets"),
    "save_model": ("axlebox.process.modelfile", "save_model"),
    "load_model": ("axlebox.process.modelfile", "load_model"),
    "reconstruct": ("axlebox.process.reconstruct", "reconstruct_ride"),
    "score_ride": ("axlebox.process.reconstruct", "score_ride"),
    "export_ride": ("axlebox.export", "export_ride"),
    "write_recording": ("axlebox.viz", "write_recording"),
    "run_batch": ("axlebox.batch", "run_batch"),
}

__all__ = ["__version__", *_ENTRY_POINTS]

__getattr__, __dir__ = lazy_exports(__name__, renamed=_ENTRY_POINTS)

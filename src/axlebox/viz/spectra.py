"""Frequency-domain comparison of reconstructed and reference signals (the paper's Fig. 3).

Pure functions: Welch PSDs of the standardised signals (linear and dB) and the
magnitude-squared coherence, from :func:`axlebox.process.invert.spectra`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from axlebox.ingest import RideTable
from axlebox.process.invert import spectra as welch_spectra
from axlebox.viz.series import Plot

__all__ = ["SpectrumComparison", "compare_spectra", "plan_spectra"]

FloatArray = NDArray[np.float64]

#: Fewest jointly valid samples a spectrum is computed from (one 256-sample Welch segment).
MIN_SAMPLES = 256


@dataclass(frozen=True)
class SpectrumComparison:
    """Spectra of one reconstructed signal against its references.

    Attributes
    ----------
    entity : str
        Entity path prefix, e.g. ``/spectra/force/ws1_left/z``.
    title : str
    reconstructed : str
        The ``recon.`` signal.
    references : tuple of str
        Measured and/or truth signals, one spectrum and one coherence each.
    roles : tuple of str
        Role of each reference (``measured``, ``truth``).
    frequency : ndarray, shape (n_freq,)
        Hz.
    psd : dict of str to ndarray
        Role (``reconstructed``, ``measured``, ``truth``) → PSD of the standardised signal,
        1/Hz.
    psd_db : dict of str to ndarray
        The same in dB (``10·log10``).
    coherence : dict of str to ndarray
        Reference role → magnitude-squared coherence with the reconstruction, in [0, 1].
    samples : int
        Samples used (where all signals are valid).
    """

    entity: str
    title: str
    reconstructed: str
    references: tuple[str, ...]
    roles: tuple[str, ...]
    frequency: FloatArray
    psd: dict[str, FloatArray]
    psd_db: dict[str, FloatArray]
    coherence: dict[str, FloatArray]
    samples: int


def _joint_valid_run(table: RideTable, names: tuple[str, ...]) -> slice:
    """The longest run of samples where every named signal is valid and finite."""
    ok = np.ones(len(table), dtype=bool)
    for n in names:
        ok &= np.asarray(table.valid[n], bool) & np.isfinite(table.signals[n])
    if not ok.any():
        return slice(0, 0)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], ok.astype(np.int8), [0]])))
    starts, stops = edges[::2], edges[1::2]
    k = int(np.argmax(stops - starts))
    return slice(int(starts[k]), int(stops[k]))


def compare_spectra(
    table: RideTable, plot: Plot, *, nperseg: int = 1024
) -> SpectrumComparison | None:
    """Spectra and coherence of a comparing plot's reconstruction against its references.

    Uses the longest stretch where all the plot's signals are valid (Welch needs contiguous
    samples). Returns ``None`` when the plot compares nothing or the stretch is shorter than
    :data:`MIN_SAMPLES`, or a signal is constant there.
    """
    if not plot.compares:
        return None
    roles = plot.roles
    recon = plot.signals[roles.index("reconstructed")]
    refs = tuple(s for s, r in zip(plot.signals, roles, strict=True) if r != "reconstructed")
    ref_roles = tuple(r for r in roles if r != "reconstructed")
    run = _joint_valid_run(table, plot.signals)
    n = run.stop - run.start
    if n < MIN_SAMPLES:
        return None
    u_hat = np.asarray(table.signals[recon][run], dtype=np.float64)
    psd: dict[str, FloatArray] = {}
    psd_db: dict[str, FloatArray] = {}
    coh: dict[str, FloatArray] = {}
    freq: FloatArray = np.zeros(0)
    for ref, role in zip(refs, ref_roles, strict=True):
        u = np.asarray(table.signals[ref][run], dtype=np.float64)
        if np.std(u) == 0.0 or np.std(u_hat) == 0.0:
            return None
        sp = welch_spectra(u, u_hat, fs=table.rate_hz, nperseg=nperseg)
        freq = sp.f
        psd[role], psd_db[role], coh[role] = sp.psd_true, sp.psd_true_db, sp.coherence
        psd["reconstructed"], psd_db["reconstructed"] = sp.psd_est, sp.psd_est_db
    return SpectrumComparison(
        entity="/spectra" + plot.entity,
        title=plot.title,
        reconstructed=recon,
        references=refs,
        roles=ref_roles,
        frequency=np.asarray(freq, dtype=np.float64),
        psd=psd,
        psd_db=psd_db,
        coherence=coh,
        samples=int(n),
    )


def plan_spectra(
    table: RideTable, plots: tuple[Plot, ...], *, nperseg: int = 1024
) -> tuple[SpectrumComparison, ...]:
    """:func:`compare_spectra` for every plot that compares a reconstruction with a reference."""
    out = (compare_spectra(table, p, nperseg=nperseg) for p in plots)
    return tuple(c for c in out if c is not None)

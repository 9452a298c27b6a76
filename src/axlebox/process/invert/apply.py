r"""Running an :class:`~axlebox.process.invert.inverse.Inverse`: streaming and batch.

:func:`apply_inverse` is the streaming causal filter (second-order sections, state in and
out, so feeding a record in chunks gives the same output as one call). Its output lags the
input by ``inv.preview`` samples: ``u_c(t) = û(t − preview)``.

:func:`reconstruct` is the batch reconstruction of a whole record: the causal part forwards,
the anti-causal part (``method="noncausal"``) backwards in time, then the preview shifted
out so that ``û(t)`` lines up with ``y(t)``. The record is padded with ``preview`` zeros at
its end (the unknown future is taken as rest); the last ``preview`` samples depend on that
future and are held at the last sample that does not.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from scipy.signal import lfilter, sosfilt

from axlebox.errors import InputError
from axlebox.process.arrays import FloatArray, as_signal
from axlebox.process.invert.inverse import Inverse

__all__ = ["apply_inverse", "filter_like", "initial_state", "reconstruct", "state_size"]


def state_size(inv: Inverse) -> int:
    """Length of the streaming state: ``2·n_sections + len(inv.fir) − 1``."""
    return 2 * inv.sos.shape[0] + inv.fir.size - 1


def initial_state(inv: Inverse) -> FloatArray:
    """Zero (at rest) state for :func:`apply_inverse`, shape ``(state_size(inv),)``."""
    return np.zeros(state_size(inv))


def apply_inverse(
    inv: Inverse, y: ArrayLike, *, zi: ArrayLike | None = None
) -> tuple[FloatArray, FloatArray]:
    r"""Filter ``y`` through the causal inverse, carrying the state (streaming).

    Each section ``k`` runs the transposed direct form II of scipy's ``sosfilt``,

    .. math::

        a_{0}\,v(t) = b_{0}\,x(t) + b_{1}\,x(t-1) + b_{2}\,x(t-2)
                      - a_{1}\,v(t-1) - a_{2}\,v(t-2),

    the sections in cascade. The output is the reconstructed input delayed by
    ``inv.preview`` samples.

    Parameters
    ----------
    inv : Inverse
        A causal inverse (any method but ``"noncausal"``).
    y : array_like, shape (n_samples,)
        A chunk of the measured response.
    zi : array_like, shape (state_size(inv),), optional
        State returned by the previous call; ``None`` starts at rest. Layout: the sections'
        state ``(n_sections, 2)`` flattened row by row, then the FIR's ``len(fir) − 1``
        (``preview`` method only).

    Returns
    -------
    u : ndarray, shape (n_samples,)
        ``û(t − preview)`` for the samples of this chunk.
    zf : ndarray, shape (state_size(inv),)
        State to pass as ``zi`` with the next chunk.
    """
    if not inv.causal:
        raise InputError(
            f"method {inv.method!r} has an anti-causal part and cannot stream; "
            f"use reconstruct() on the whole record"
        )
    x = as_signal(y, "y", min_len=0)
    size = state_size(inv)
    if zi is None:
        state = np.zeros(size)
    else:
        state = np.array(zi, dtype=np.float64, copy=True)
        if state.shape != (size,):
            raise InputError(f"zi must have shape ({size},), got {state.shape}")
    if x.size == 0:
        return x, state
    n_sos = 2 * inv.sos.shape[0]
    if inv.fir.size > 1:
        # a = [1, 0], not [1]: scipy filters a = [1] by convolution and adds zi afterwards, a
        # different rounding per chunk; the recursion keeps chunked == whole bit for bit
        x, fir_zf = lfilter(inv.fir, [1.0, 0.0], x, zi=state[n_sos:])
    else:
        fir_zf = state[n_sos:]
    u, sos_zf = sosfilt(np.array(inv.sos), x, zi=state[:n_sos].reshape(-1, 2))
    return u, np.concatenate([sos_zf.reshape(-1), fir_zf])


def reconstruct(inv: Inverse, y: ArrayLike, *, zero_phase: bool = True) -> FloatArray:
    r"""Reconstruct the input from a whole record ``y`` (batch, delay compensated).

    .. math::

        \hat u(t) = \Big[ H_c(q^{-1})\,A_{anti}(q)^{-1}\,y \Big](t + n_{pre}),

    ``H_c`` run forwards (sections), ``1/A_anti(q)`` run on the time-reversed signal, and
    the ``preview`` advance taken out.

    An inverse with a high-pass (zeros at DC) gives back ``HP(q⁻¹)·u``, whose phase lag
    above the cut-off spoils a comparison with the true input — and long waves, just above
    the cut-off, carry most of a profile's variance. With ``zero_phase=True`` the output is
    run backwards through the same high-pass once more, so the result is the zero-phase
    ``|HP|²·u`` (−6 dB at the cut-off); :func:`filter_like` filters a true input the same way.

    Parameters
    ----------
    inv : Inverse
        Any inverse.
    y : array_like, shape (n_samples,)
        The measured response, starting at rest.
    zero_phase : bool
        Cancel the high-pass's phase by a backward pass (no effect without a high-pass).

    Returns
    -------
    ndarray, shape (n_samples,)
        ``û`` aligned with ``y``; its last ``preview`` samples are held (they would need
        ``y`` after the end of the record).
    """
    x = as_signal(y, "y")
    n = x.size
    ext = np.concatenate([x, np.zeros(inv.preview)])
    if not inv.causal:
        ext = lfilter([1.0], inv.anti, ext[::-1])[::-1]
    if inv.fir.size > 1:
        ext = lfilter(inv.fir, [1.0, 0.0], ext)
    u = sosfilt(np.array(inv.sos), ext)
    out: FloatArray = np.ascontiguousarray(u[inv.preview : inv.preview + n])
    if 0 < inv.preview < n:
        # û(t) for t > n − 1 − preview needs y after the record: hold the last one known
        out[n - inv.preview :] = out[n - inv.preview - 1]
    hp = inv.highpass_sos()
    if zero_phase and hp is not None:
        out = np.ascontiguousarray(sosfilt(hp, out[::-1])[::-1])
    return out


def filter_like(inv: Inverse, u: ArrayLike, *, zero_phase: bool = True) -> FloatArray:
    r"""Filter a true input ``u`` the way :func:`reconstruct` band-limits its estimate.

    What an exact reconstruction returns instead of ``u``: the reference filter's low-pass
    ``((1 − Td)/(1 − Td q⁻¹))^{nk}`` (when ``Td > 0``), the high-pass that replaces zeros at
    DC (forwards, and with ``zero_phase`` backwards too) — and nothing else. Score
    ``reconstruct(inv, y)`` against ``filter_like(inv, u)`` to measure the inversion rather
    than the chosen band.

    Parameters
    ----------
    inv : Inverse
        The inverse.
    u : array_like, shape (n_samples,)
        True input.
    zero_phase : bool
        As in :func:`reconstruct`.
    """
    x = as_signal(u, "u")
    if inv.td > 0.0 and inv.nk:
        x = lfilter([(1.0 - inv.td) ** inv.nk], np.poly(np.full(inv.nk, inv.td)), x)
    hp = inv.highpass_sos()
    if hp is not None:
        x = sosfilt(hp, x)
        if zero_phase:
            x = sosfilt(hp, x[::-1])[::-1]
    out: FloatArray = np.ascontiguousarray(x)
    return out

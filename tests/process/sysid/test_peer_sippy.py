"""Agreement with SIPPY (``sippy-unipi``, bench-only) where it is right, conventions matched.

SIPPY's delay ``theta`` is MATLAB's ``nk − 1``; its ARX ``Vn`` is ``e'e/(2N)`` computed on
``y/std(y)`` (so MATLAB's loss is ``2·Vn·std(y)²``); its OE leaves the first output samples free
(initial conditions effectively estimated), so it is compared with ``initial="estimate"``.
Skipped when SIPPY is not installed.
"""

from __future__ import annotations

import contextlib
import io
import warnings
from typing import Any

import numpy as np
import pytest

from axlebox.process import PolyModel, arx, oe

from ._systems import Record

sippy = pytest.importorskip("sippy_unipi")


def _run(y: np.ndarray, u: np.ndarray, method: str, **kw: Any) -> Any:
    with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return sippy.system_identification(y, u, method, **kw)


def _ba(model: Any) -> tuple[np.ndarray, np.ndarray]:
    num = np.atleast_1d(np.squeeze(np.asarray(model.G.num[0][0], dtype=float)))
    den = np.atleast_1d(np.squeeze(np.asarray(model.G.den[0][0], dtype=float)))
    num = np.concatenate([np.zeros(den.size - num.size), num])
    return num / den[0], den / den[0]


def test_arx_matches_sippy_with_theta_equal_nk_minus_one(arx_data: Record) -> None:
    y, u = arx_data.y[:1500], arx_data.u[:1500]
    ours = arx(y, u, 2, 2, 1)
    peer = _run(y, u, "ARX", ARX_orders=[2, 2, 0])  # theta = 0 is nk = 1
    b, a = _ba(peer)
    np.testing.assert_allclose(a, ours.A, atol=1e-8)
    np.testing.assert_allclose(b, ours.B, atol=1e-8)
    # SIPPY's Vn is half the loss e'e/N of the standardised output
    assert 2 * peer.Vn * np.std(y) ** 2 == pytest.approx(ours.noise_variance, rel=1e-8)


def test_oe_matches_sippy(coloured_data: Record) -> None:
    y, u = coloured_data.y[:1500], coloured_data.u[:1500]
    ours = oe(y, u, 2, 2, 1, tol=1e-10, initial="estimate")
    b, a = _ba(_run(y, u, "OE", OE_orders=[2, 2, 0]))
    np.testing.assert_allclose(a, ours.F, atol=2e-3)
    np.testing.assert_allclose(b, ours.B, atol=1e-2)
    # on MATLAB's zero-initial-state loss our optimum is at least as good as SIPPY's model
    zero = oe(y, u, 2, 2, 1, tol=1e-10)
    peer = PolyModel(A=[1.0], B=b, F=a)
    e_peer, e_ours = peer.residuals(y, u), zero.residuals(y, u)
    assert float(e_ours @ e_ours) <= float(e_peer @ e_peer)

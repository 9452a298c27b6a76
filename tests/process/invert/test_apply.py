"""apply_inverse (streaming) and reconstruct (batch)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from axlebox.errors import InputError
from axlebox.process.invert import (
    apply_inverse,
    initial_state,
    invert,
    reconstruct,
    state_size,
)

from ._systems import B_DC, B_MIN, B_NMP_CPLX, FS, A, simulate, white


def _inverses() -> list:
    return [
        invert(B_MIN, A, method="direct", td=0.4),
        invert(B_NMP_CPLX, A, method="reflect"),
        invert(B_NMP_CPLX, A, method="zpetc"),
        invert(B_NMP_CPLX, A, method="preview"),
        invert(B_DC, A, ts=1.0 / FS, highpass_hz=0.4),
    ]


@pytest.mark.parametrize(
    "inv", _inverses(), ids=["direct", "reflect", "zpetc", "preview", "highpass"]
)
def test_chunked_equals_one_shot(inv) -> None:
    y = simulate(B_NMP_CPLX, white(5000, 10))
    whole, zf_whole = apply_inverse(inv, y)
    rng = np.random.default_rng(11)
    cuts = np.sort(rng.choice(np.arange(1, y.size), size=40, replace=False))
    cuts = np.concatenate([[0, 0, 1], cuts, [y.size, y.size]])  # empty and 1-sample chunks too
    zi = initial_state(inv)
    parts = []
    for lo, hi in itertools.pairwise(cuts):
        out, zi = apply_inverse(inv, y[lo:hi], zi=zi)
        parts.append(out)
    np.testing.assert_array_equal(np.concatenate(parts), whole)
    np.testing.assert_array_equal(zi, zf_whole)


def test_streaming_output_is_the_reconstruction_delayed_by_the_preview() -> None:
    inv = invert(B_NMP_CPLX, A, method="zpetc")
    y = simulate(B_NMP_CPLX, white(2000, 12))
    u_stream, _ = apply_inverse(inv, y)
    u_batch = reconstruct(inv, y)
    p = inv.preview
    np.testing.assert_allclose(u_stream[p:], u_batch[:-p], atol=1e-12)


def test_inputs_not_mutated() -> None:
    inv = invert(B_MIN, A)
    y = white(300, 13)
    zi = initial_state(inv) + 0.1
    y0, zi0 = y.copy(), zi.copy()
    apply_inverse(inv, y, zi=zi)
    reconstruct(inv, y)
    np.testing.assert_array_equal(y, y0)
    np.testing.assert_array_equal(zi, zi0)


def test_noncausal_does_not_stream_and_bad_state_is_refused() -> None:
    with pytest.raises(InputError, match="cannot stream; use reconstruct"):
        apply_inverse(invert(B_NMP_CPLX, A, method="noncausal"), np.zeros(10))
    inv = invert(B_MIN, A)
    with pytest.raises(InputError, match=r"zi must have shape \(2,\), got \(3,\)"):
        apply_inverse(inv, np.zeros(10), zi=np.zeros(3))
    assert state_size(invert(B_NMP_CPLX, A, method="preview")) == 2 + 60


@pytest.mark.parametrize("tol", [1e-4, 1e-8])
def test_preview_method_streams_the_noncausal_inverse(tol: float) -> None:
    y = simulate(B_NMP_CPLX, white(6000, 14))
    u = white(6000, 14)
    inv = invert(B_NMP_CPLX, A, method="preview", preview_tol=tol)
    assert inv.causal and inv.stable and inv.fir.size > 1
    exact = reconstruct(invert(B_NMP_CPLX, A, method="noncausal"), y)
    u_stream, _ = apply_inverse(inv, y)
    p = inv.preview
    err = np.abs(u_stream[p:] - exact[:-p])[200:-200]
    assert err.max() < 20 * tol * np.abs(u).max()
    assert err.max() > 0.0

"""Bad-input table for the inverse, public-API policing, and the PolyModel hand-over."""

from __future__ import annotations

import inspect

import numpy as np
import pytest
from scipy.signal import lfilter

import axlebox.process.invert as inv_pkg
from axlebox.errors import AxleboxError, InputError, OrderError
from axlebox.process.invert import invert, reconstruct, split_zeros

from ._systems import B_DC, B_MIN, A, white


@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        ({"b": []}, OrderError, "polynomial b is empty"),
        ({"b": [0.0, 0.0]}, OrderError, "b is all zeros"),
        ({"a": [0.0, 1.0]}, OrderError, r"a\[0\] must be non-zero"),
        ({"b": [0.0, np.nan]}, InputError, "non-finite"),
        ({"a": [1.0, np.inf]}, InputError, "non-finite"),
        ({"method": "magic"}, InputError, "unknown inversion method 'magic'"),
        ({"td": 1.0}, InputError, r"td must be in \[0, 1\)"),
        ({"td": -0.1}, InputError, r"td must be in \[0, 1\)"),
        ({"ts": 0.0}, InputError, "ts must be a finite number > 0"),
        ({"highpass_hz": -1.0}, InputError, "highpass_hz must be"),
        ({"highpass_hz": 80.0, "ts": 1 / 150}, InputError, "below Nyquist"),
        ({"b": B_DC}, InputError, r"zero\(s\) at z = 1"),
        (
            {"b": B_DC, "highpass_hz": 0.5, "ts": 1 / 150, "highpass_order": 1},
            InputError,
            "highpass_order must be ≥ the 2",
        ),
        ({"uc_tol": -1.0}, InputError, "uc_tol must be"),
    ],
)
def test_bad_invert_inputs(kwargs: dict, exc: type, match: str) -> None:
    args = {"b": B_MIN, "a": A, **kwargs}
    b, a = args.pop("b"), args.pop("a")
    with pytest.raises(exc, match=match):
        invert(b, a, **args)


@pytest.mark.parametrize(
    ("y", "match"),
    [
        (np.zeros((10, 2)), r"y must have shape \(n_samples,\), got shape \(10, 2\)"),
        ([], "at least 1 samples"),
        ([0.0, np.nan], "non-finite"),
    ],
)
def test_bad_reconstruct_inputs(y: object, match: str) -> None:
    with pytest.raises(InputError, match=match):
        reconstruct(invert(B_MIN, A), y)


def test_errors_are_axlebox_and_builtin() -> None:
    with pytest.raises(AxleboxError):
        invert(B_MIN, A, method="magic")
    with pytest.raises(ValueError, match="magic"):
        invert(B_MIN, A, method="magic")


def test_every_public_name_is_documented() -> None:
    for name in inv_pkg.__all__:
        obj = getattr(inv_pkg, name)
        if inspect.isfunction(obj) or inspect.isclass(obj):
            assert inspect.getdoc(obj), f"{name} has no docstring"
            if inspect.isfunction(obj):
                params = [
                    p
                    for p in inspect.signature(obj).parameters.values()
                    if p.kind is p.KEYWORD_ONLY
                ]
                doc = inspect.getdoc(obj) or ""
                for p in params:
                    assert p.name in doc, f"{name}: keyword {p.name!r} is not documented"


def test_split_zeros_sorts_by_place() -> None:
    b = np.convolve(np.convolve([0.0, 1.0, -1.0], [1.0, 1.0]), np.poly([0.5, 2.0]))
    s = split_zeros(b)
    assert s.dc.size == 1 and s.circle.size == 1 and s.unstable.size == 1 and s.stable.size == 1


def test_polymodel_hand_over() -> None:
    """What the fit/reconstruct layer does: invert(*model.to_ba(), ts=model.Ts)."""
    sysid = pytest.importorskip("axlebox.process.sysid")
    model = sysid.PolyModel(
        A=[1.0], B=[0.0, 1.0, -1.8, 0.6], F=[1.0, -1.5, 0.7], Ts=1 / 150, structure="oe"
    )
    b, a = model.to_ba()
    inv = invert(b, a, method="noncausal", ts=model.Ts)
    u = white(3000, 50)
    u_hat = reconstruct(inv, model.simulate(u))
    np.testing.assert_allclose(u_hat[200:-200], u[200:-200], atol=1e-8)
    np.testing.assert_allclose(model.simulate(u), lfilter(b, a, u), atol=1e-12)

"""Policing the export package: documented public API, keyword-only options, schema docs."""

from __future__ import annotations

import inspect

import pytest

import axlebox.export as export
from axlebox.export.schema import describe

FUNCTIONS = [getattr(export, n) for n in export.__all__ if inspect.isfunction(getattr(export, n))]


@pytest.mark.parametrize("func", FUNCTIONS, ids=lambda f: f.__name__)
def test_public_functions_are_documented(func):
    doc = inspect.getdoc(func) or ""
    assert doc.strip(), f"{func.__name__} has no docstring"
    params = [p for p in inspect.signature(func).parameters if p not in ("self",)]
    if len(params) > 1:
        assert "Parameters" in doc or func.__name__ in ("safe_name",), func.__name__


@pytest.mark.parametrize(
    ("func", "positional"),
    [
        (export.export_ride, 2),
        (export.export_rides, 2),
        (export.export_files, 2),
        (export.update_passes, 1),
        (export.ride_segments, 1),
        (export.segment_stats, 2),
        (export.align_profiles, 4),
        (export.safe_name, 1),
    ],
)
def test_options_are_keyword_only(func, positional):
    params = list(inspect.signature(func).parameters.values())
    assert all(p.kind is p.POSITIONAL_OR_KEYWORD for p in params[:positional])
    assert all(p.kind in (p.KEYWORD_ONLY, p.VAR_KEYWORD) for p in params[positional:])


def test_every_column_has_a_unit_or_none_and_a_meaning():
    for cols in (
        export.SAMPLES_HEAD,
        export.RIDES_COLUMNS,
        export.SEGMENTS_COLUMNS,
        export.PASSES_COLUMNS,
        export.ALIGNMENTS_COLUMNS,
    ):
        names = [c.name for c in cols]
        assert len(set(names)) == len(names)
        assert all(c.description for c in cols)
        assert describe(cols).count("\n") == len(cols) + 1

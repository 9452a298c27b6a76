"""Policing the subpackage: every public name documented, docstring examples run."""

from __future__ import annotations

import doctest
import importlib
import inspect

import pytest

import axlebox.process.sysid as sysid

MODULES = ["arx", "criteria", "iv", "pem", "polymodel", "report", "search", "validation"]


@pytest.mark.parametrize("name", sysid.__all__)
def test_public_names_have_docstrings(name: str) -> None:
    obj = getattr(sysid, name)
    if inspect.isfunction(obj) or inspect.isclass(obj):
        assert inspect.getdoc(obj), f"{name} has no docstring"


@pytest.mark.parametrize("module", MODULES)
def test_docstring_examples(module: str) -> None:
    mod = importlib.import_module(f"axlebox.process.sysid.{module}")
    assert mod.__doc__
    result = doctest.testmod(mod, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0

"""Policing the public API: every public name documented; the entry points document every
parameter in a numpydoc ``Parameters`` section (the names a user reads in ``help()``)."""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re

import pytest

import axlebox

MODULES = sorted(m.name for m in pkgutil.walk_packages(axlebox.__path__, "axlebox."))
#: What the README and the top-level package send users to
ENTRY_POINTS = [
    "axlebox.ingest.read_ride",
    "axlebox.ingest.load_ride",
    "axlebox.ingest.ingest_file",
    "axlebox.process.pipeline.load_rides",
    "axlebox.process.pipeline.fit_files",
    "axlebox.process.pipeline.reconstruct_files",
    "axlebox.process.fit.fit_targets",
    "axlebox.process.reconstruct.reconstruct_ride",
    "axlebox.export.export_ride",
    "axlebox.export.export_files",
    "axlebox.viz.write_recording",
    "axlebox.batch.run_batch",
    "axlebox.sim.simulate_fleet",
    "axlebox.sim.fleet_rides",
    "axlebox.demo.run_demo",
]


def _public(module: str) -> list[tuple[str, object]]:
    mod = importlib.import_module(module)
    return [
        (f"{module}.{name}", obj)
        for name in getattr(mod, "__all__", ())
        if (inspect.isfunction(obj := getattr(mod, name, None)) or inspect.isclass(obj))
        and obj.__module__ == module
    ]


def _documented(doc: str) -> set[str]:
    """Parameter names of a numpydoc ``Parameters`` section (``a, b : type`` lines too)."""
    section = re.search(r"^Parameters\n-+\n(.*?)(?:^\w[\w ]*\n-+\n|\Z)", doc, re.S | re.M)
    if not section:
        return set()
    names: set[str] = set()
    for line in section.group(1).splitlines():
        if line and not line[0].isspace():
            head = line.split(" : ")[0].replace("\\", "")
            names |= {n.strip().lstrip("*") for n in head.split(",") if n.strip()}
    return names


def test_the_section_reader_reads_numpydoc() -> None:
    doc = "x\n\nParameters\n----------\na, b : int\n    A.\n**kw\n    K.\n\nReturns\n-------\nc\n"
    assert _documented(doc) == {"a", "b", "kw"}
    assert _documented("no section") == set()


@pytest.mark.parametrize("module", MODULES)
def test_every_public_name_has_a_docstring(module: str) -> None:
    bare = [name for name, obj in _public(module) if not inspect.getdoc(obj)]
    assert not bare, f"no docstring: {', '.join(bare)}"


@pytest.mark.parametrize("path", ENTRY_POINTS)
def test_entry_points_document_every_parameter(path: str) -> None:
    module, _, name = path.rpartition(".")
    func = getattr(importlib.import_module(module), name)
    params = set(inspect.signature(func).parameters)
    missing = params - _documented(inspect.getdoc(func) or "")
    assert not missing, f"{path}: undocumented parameters {sorted(missing)}"

"""The top-level package: the main entry points, imported lazily; the README's example runs."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

import axlebox
from axlebox.batch import run_batch
from axlebox.export import export_ride
from axlebox.ingest import load_ride, read_ride
from axlebox.process.fit import fit_targets
from axlebox.process.modelfile import load_model, save_model
from axlebox.process.pipeline import load_rides
from axlebox.process.reconstruct import reconstruct_ride, score_ride
from axlebox.viz import write_recording

README = Path(__file__).resolve().parents[1] / "README.md"


def test_the_entry_points_are_the_stages_functions():
    assert axlebox.read_ride is read_ride
    assert axlebox.load_ride is load_ride
    assert axlebox.load_rides is load_rides
    assert axlebox.fit is fit_targets
    assert axlebox.save_model is save_model and axlebox.load_model is load_model
    assert axlebox.reconstruct is reconstruct_ride and axlebox.score_ride is score_ride
    assert axlebox.export_ride is export_ride
    assert axlebox.write_recording is write_recording
    assert axlebox.run_batch is run_batch
    assert set(axlebox.__all__) <= set(dir(axlebox))


def test_an_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="has no attribute 'fitt'"):
        _ = axlebox.fitt


def test_importing_the_package_imports_no_numerics():
    code = (
        "import sys, axlebox; "
        "print(sorted(m for m in ('numpy', 'scipy', 'pyarrow') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


@pytest.mark.slow
def test_the_readmes_python_example_runs(tmp_path, monkeypatch):
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)
    (example,) = [b for b in blocks if "import axlebox\n" in b]
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(compile(example, "README.md", "exec"), namespace)  # our own README
    assert (tmp_path / "model.json").is_file() and (tmp_path / "ride.rrd").stat().st_size > 0
    assert any((tmp_path / "dataset" / "samples").rglob("*.parquet"))
    report = namespace["report"]
    assert report.exit_code == 0 and len(report.ok) == len(namespace["logs"])


def test_a_light_module_of_a_stage_imports_none_of_its_numerics():
    """The batch process reads options, thresholds and logs' hashes: importing those modules
    must not import the stages' numerics (each package's names are imported on first use)."""
    code = (
        "import sys, axlebox.batch.run, axlebox.ingest.options, axlebox.export.thresholds; "
        "print(sorted(m for m in ('scipy', 'numba', 'pyarrow', 'axlebox.process') "
        "if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


@pytest.mark.parametrize("package", ["axlebox", "axlebox.ingest", "axlebox.export"])
def test_every_exported_name_of_a_lazy_package_resolves(package):
    import importlib

    mod = importlib.import_module(package)
    for name in mod.__all__:
        assert getattr(mod, name) is not None, name
    with pytest.raises(AttributeError, match=f"module '{package}' has no attribute 'nope'"):
        _ = mod.nope

"""Model files written by an earlier axlebox still load and reconstruct the same numbers.

``data/model-v1*.json`` were written by the schema-1 code (SISO parts at the target's top level),
``data/model-v1-expected.npz`` holds what that code reconstructed from the synthetic ride below.
"""

import json
import warnings
from pathlib import Path
from types import MappingProxyType

import numpy as np
import pytest

from axlebox.errors import AxleboxWarning, ConfigError
from axlebox.ingest import RideTable
from axlebox.process.modelfile import SCHEMA_VERSION, load_model, save_model
from axlebox.process.reconstruct import reconstruct_ride
from axlebox.process.siso import SisoInverse

DATA = Path(__file__).parent / "data"
FILES = ("model-v1.json", "model-v1-siso.json")


def _synthetic(model, n=900, seed=0) -> RideTable:
    rng = np.random.default_rng(seed)
    names = sorted({c for t in model.targets for c in t.needs} | {"vehicle.speed"})
    signals = {c: rng.standard_normal(n) for c in names}
    signals["vehicle.speed"] = 20 + 0.01 * np.arange(n)
    return RideTable(
        np.arange(n, dtype=np.int64) * 6_666_667,
        np.cumsum(signals["vehicle.speed"]) / 150,
        MappingProxyType(signals),
        MappingProxyType({c: np.ones(n, bool) for c in names}),
        MappingProxyType(dict.fromkeys(names, "m/s^2")),
        150.0,
        MappingProxyType({"ride_id": "synthetic"}),
    )


def _recon(model):
    with warnings.catch_warnings():  # random channels lie outside the fitted domain
        warnings.simplefilter("ignore", AxleboxWarning)
        table = reconstruct_ride(_synthetic(model), model)
    return {c: table.signals[c] for c in table.names if c.startswith("recon.")}


@pytest.mark.parametrize("name", FILES)
def test_a_version_1_file_reconstructs_as_it_did(name):
    expected = np.load(DATA / "model-v1-expected.npz")
    got = _recon(load_model(DATA / name))
    want = {k.split(":", 1)[1]: expected[k] for k in expected.files if k.startswith(name + ":")}
    assert sorted(got) == sorted(want) and want
    for column, values in want.items():
        np.testing.assert_allclose(
            got[column], values, rtol=1e-12, atol=1e-9 * np.nanmax(np.abs(values))
        )


def test_a_version_1_siso_target_reads_into_the_siso_inverse():
    (target,) = load_model(DATA / "model-v1-siso.json").targets
    assert isinstance(target.inverse, SisoInverse)
    raw = json.loads((DATA / "model-v1-siso.json").read_text())["targets"][0]
    assert target.inverse.output == raw["output"] == "axlebox_fl.acc.z"
    assert target.inverse.offset == raw["offset"] > 10_000  # the static wheel load, N
    assert target.describe() == f"siso {raw['validation']['structure']}, reflect inverse"


@pytest.mark.parametrize("name", FILES)
def test_saving_writes_the_current_version_with_the_same_numbers(name, tmp_path):
    model = load_model(DATA / name)
    save_model(model, tmp_path / "m.json")
    assert json.loads((tmp_path / "m.json").read_text())["schema_version"] == SCHEMA_VERSION == 2
    again = load_model(tmp_path / "m.json")
    for column, values in _recon(model).items():
        np.testing.assert_array_equal(_recon(again)[column], values)


def test_a_future_version_is_refused(tmp_path):
    d = json.loads((DATA / "model-v1-siso.json").read_text())
    d["schema_version"] = 3
    (tmp_path / "m.json").write_text(json.dumps(d))
    with pytest.raises(
        ConfigError, match=r"schema version 3 is not supported \(this axlebox reads 1, 2\)"
    ):
        load_model(tmp_path / "m.json")

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from axlebox.errors import ConfigError
from axlebox.process.modelfile import load_model


@pytest.mark.parametrize(
    ("content", "match"),
    [
        (b"\x89PNG", "not a JSON model file"),
        (b"[1, 2]", "not an axlebox model file"),
        (
            json.dumps({"schema": "axlebox.model", "schema_version": 99}).encode(),
            "model schema version 99 is not supported",
        ),
        (
            json.dumps(
                {
                    "schema": "axlebox.model",
                    "schema_version": 1,
                    "rate_hz": 150,
                    "identification_rides": [],
                    "validation_rides": [],
                    "targets": [{"name": "x", "method": "magic"}],
                }
            ).encode(),
            "unknown method 'magic'",
        ),
        (
            json.dumps(
                {
                    "schema": "axlebox.model",
                    "schema_version": 1,
                    "rate_hz": 150,
                    "identification_rides": [],
                    "validation_rides": [],
                    "targets": [{"name": "x", "method": "miso", "inverse": {}}],
                }
            ).encode(),
            "invalid target entry",
        ),
        (
            json.dumps({"schema": "axlebox.model", "schema_version": 1}).encode(),
            r"rate_hz must be a number in \(0, 10000\], got None",
        ),
    ],
)
def test_bad_model_files(tmp_path, content, match):
    p = tmp_path / "model.json"
    p.write_bytes(content)
    with pytest.raises(ConfigError, match=match) as err:
        load_model(p)
    assert str(err.value).startswith(str(p))


def test_missing_model_file(tmp_path):
    with pytest.raises(ConfigError, match="model file not found"):
        load_model(tmp_path / "none.json")


@pytest.fixture(scope="module")
def model_json(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """A real model file: one multi-channel and one SISO target, fitted on short rides."""
    from axlebox.process.fit import FitOptions
    from axlebox.process.pipeline import fit_files
    from axlebox.sim import simulate_fleet

    base = tmp_path_factory.mktemp("model")
    rides = list(simulate_fleet(base / "rides", rides=3, seed=4, duration_s=6.0))
    fit_files(
        rides,
        base / "miso.json",
        targets=["ws1_left.force.z"],
        options=FitOptions(methods=("miso",), lags=(3,)),
    )
    fit_files(
        rides,
        base / "siso.json",
        targets=["ws1_left.force.z"],
        options=FitOptions(methods=("siso",), structures=("arx",), max_order=3),
    )
    miso = json.loads((base / "miso.json").read_text())
    siso = json.loads((base / "siso.json").read_text())
    miso["targets"].append(siso["targets"][0] | {"name": "ws1_right.force.z"})
    return miso


def _set(path: str, value: Any) -> Callable[[dict[str, Any]], None]:
    """A mutation: the key at ``path`` (dots; integers index lists) set to ``value``."""

    def mutate(d: dict[str, Any]) -> None:
        keys = [int(k) if k.isdigit() else k for k in path.split(".")]
        for k in keys[:-1]:
            d = d[k]
        d[keys[-1]] = value

    return mutate


MUTANTS = [
    (
        "miso coefficient null",
        _set("targets.0.inverse.coef.3", None),
        r"targets\[0\]\.inverse\.coef holds NaN",
    ),
    ("miso scale a string", _set("targets.0.inverse.scale.0", "x"), "invalid"),
    ("miso offset null", _set("targets.0.inverse.offset", None), "invalid"),
    ("miso lags huge", _set("targets.0.inverse.spec.lags", 10**9), "lags|coefficients"),
    ("miso unknown feature", _set("targets.0.inverse.spec.kinds", ["magic"]), "feature kinds"),
    ("siso preview 1e12", _set("targets.1.inverse.filter.preview", 10**12), "preview must be 0 to"),
    (
        "siso sos row null",
        _set("targets.1.inverse.filter.sos.0", [None] * 6),
        r"targets\[1\]\.inverse\.filter\.sos holds NaN",
    ),
    (
        "siso b_inv null",
        _set("targets.1.inverse.filter.b_inv.0", None),
        r"targets\[1\]\.inverse\.filter\.b_inv holds",
    ),
    ("siso negative order", _set("targets.1.inverse.filter.nk", -3), "inverse.filter.nk must be"),
    ("siso model nk negative", _set("targets.1.inverse.model.nk", [-1]), "invalid target entry"),
    ("siso model A null", _set("targets.1.inverse.model.A.1", None), "A has non-finite"),
    (
        "siso ts of another rate",
        _set("targets.1.inverse.filter.ts", 0.01),
        "inverse.filter.ts is 0.01 s",
    ),
    ("rate zero", _set("rate_hz", 0), r"rate_hz must be a number in \(0, 10000\]"),
    ("rate a string", _set("rate_hz", "150"), "rate_hz must be a number"),
    ("highpass above Nyquist", _set("targets.0.highpass_hz", 100.0), "highpass_hz must be in"),
    (
        "band edge factor negative",
        _set("targets.0.uncertainty.edge_factor.0", -1.0),
        "edge_factor as many positive",
    ),
    (
        "band edge zones unordered",
        _set("targets.1.uncertainty.edge_s", [2.0, 1.0, 3.0, 4.0]),
        "edge_s",
    ),
    ("targets empty", _set("targets", []), "targets must be a non-empty list"),
    ("target a number", _set("targets.0", 7), "a targets entry must be an object"),
]


@pytest.mark.parametrize(("what", "mutate", "match"), MUTANTS, ids=[m[0] for m in MUTANTS])
def test_mutated_model_files_are_refused(
    model_json: dict[str, Any], what: str, mutate: Callable[..., None], match: str, tmp_path: Path
) -> None:
    good = tmp_path / "good.json"
    good.write_text(json.dumps(model_json))
    load_model(good)  # the unmutated file loads
    d = json.loads(json.dumps(model_json))
    mutate(d)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(d))
    with pytest.raises(ConfigError, match=match) as err:
        load_model(bad)
    assert str(err.value).startswith(f"{bad}: ") and "\n" not in str(err.value)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ('{"schema": "axlebox.model", "schema_version": 1, "rate_hz": NaN}', "NaN is not a number"),
        ('{"schema": "axlebox.model", "schema_version": 1, "rate_hz": 1e999}', "out of range"),
        ('{"a": -Infinity}', "-Infinity is not a number"),
        ("[" * 100_000 + "]" * 100_000, "nested too deep"),
    ],
)
def test_non_numbers_and_deep_nesting(tmp_path: Path, text: str, match: str) -> None:
    p = tmp_path / "m.json"
    p.write_text(text)
    with pytest.raises(ConfigError, match=match):
        load_model(p)


def test_a_huge_file_is_refused_before_it_is_read(tmp_path: Path) -> None:
    from axlebox.process.modelfile import MAX_BYTES

    p = tmp_path / "m.json"
    with p.open("wb") as f:
        f.truncate(MAX_BYTES + 1)  # sparse: nothing is written
    with pytest.raises(ConfigError, match="exceeds the"):
        load_model(p)

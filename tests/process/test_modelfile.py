import json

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
            "invalid model file",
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

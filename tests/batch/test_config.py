"""The batch configuration file: keys, types, relative paths; errors name the file and key."""

from __future__ import annotations

from pathlib import Path

import pytest

from axlebox.batch.config import BatchConfig, load_batch_config
from axlebox.errors import ConfigError
from axlebox.ingest import IngestOptions


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "conf" / "nightly.toml"
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(text)
    return p


def test_every_key_relative_paths_from_the_files_directory(tmp_path: Path) -> None:
    p = _write(
        tmp_path,
        """
logs = ["logs", "/abs/logs", "more/*.mcap"]
model = "model.json"
out = "../out"
workers = 3
max_memory_gb = 48
scheduler = "tcp://head:8786"
viz = true
verify = true
segment_m = 100

[ingest]
mapping = "fleet.toml"
rate_hz = 100
time_source = "log_time"
max_gap_s = 0.1
lenient = true
require = ["/vehicle/speed"]

[thresholds.D1]
std_m = 0.003
""",
    )
    config, keys = load_batch_config(p)
    base = p.parent.resolve()
    assert config == BatchConfig(
        logs=(str(base / "logs"), "/abs/logs", str(base / "more/*.mcap")),
        model=(base / "model.json",),
        out=base / "../out",
        workers=3,
        max_memory_gb=48.0,
        scheduler="tcp://head:8786",
        viz=True,
        verify=True,
        segment_m=100.0,
        thresholds={"D1": {"std_m": 0.003, "mean_to_peak_m": None}},
        ingest=IngestOptions(
            mapping=base / "fleet.toml",
            rate_hz=100.0,
            time_source="log_time",
            max_gap_s=0.1,
            lenient=True,
            require=("/vehicle/speed",),
        ),
        source=p.resolve(),
    )
    assert keys == {
        "logs", "model", "out", "workers", "max_memory_gb", "scheduler", "viz", "verify",
        "segment_m", "ingest", "thresholds",
    }  # fmt: skip


def test_an_empty_file_is_all_defaults(tmp_path: Path) -> None:
    config, keys = load_batch_config(_write(tmp_path, ""))
    assert keys == frozenset() and config.ingest.is_default and config.logs == ()


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("workerz = 3", "unknown key 'workerz', expected some of logs, model, out,"),
        ("workers = '3'", "workers must be an integer from 1 to 1024, got '3'"),
        ("workers = 0", "workers must be an integer from 1 to 1024, got 0"),
        ("workers = true", "workers must be an integer from 1 to 1024, got True"),
        ("max_memory_gb = 0", "max_memory_gb must be a number from 0.1 to 1e+06 GB, got 0"),
        ("max_memory_gb = '8'", "max_memory_gb must be a number from 0.1 to 1e+06 GB, got '8'"),
        ("viz = 1", "viz must be true or false, got 1"),
        ("logs = []", "logs must be a path or a list of paths, got []"),
        ("logs = [3]", "logs must be a path or a list of paths, got [3]"),
        ("model = 3", "model must be a path or a list of paths, got 3"),
        ("model = []", "model must be a path or a list of paths, got []"),
        ("segment_m = 0.5", "segment_m must be a number from 1 to 100000 m, got 0.5"),
        ("segment_m = nan", "segment_m must be a number from 1 to 100000 m, got nan"),
        ("scheduler = ''", "scheduler must be an address string, got ''"),
        ("ingest = 3", "ingest must be a table ([ingest])"),
        ("[ingest]\nrate = 100", "[ingest]: unknown key 'rate', expected some of mapping, rate_hz"),
        ("[ingest]\nrate_hz = '100'", "[ingest]: rate_hz must be a number, got '100'"),
        ("[ingest]\nrate_hz = 1e9", "[ingest]: rate_hz must be from 1 to 10000, got 1000000000.0"),
        ("[ingest]\ntime_source = 'gps'", "time_source must be one of header, publish_time, log_"),
        ("[ingest]\nstrict = true\nlenient = true", "strict and lenient exclude each other"),
        ("[ingest]\nrequire = '/a'", "[ingest]: require must be a list of topic names, got '/a'"),
        ("[ingest]\nmapping = 3", "[ingest]: mapping must be a path string, got 3"),
        ("[thresholds.D4]\nstd_m = 1", "unknown key 'thresholds.D4', expected some of D1, D2, D3"),
        ("[thresholds.D1]\nstd = 1", "unknown key 'thresholds.D1.std', expected some of std_m"),
        ("[thresholds.D1]\nstd_m = -1", "thresholds.D1.std_m must be a positive number of metres"),
        ("thresholds = 1", "thresholds must be a table of bands (D1, D2, D3)"),
        ("logs = [", "not valid TOML"),
    ],
)
def test_bad_files_are_one_line_errors_naming_file_and_key(
    tmp_path: Path, text: str, message: str
) -> None:
    p = _write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        load_batch_config(p)
    line = str(info.value)
    assert line.startswith(f"{p}: ") and message in line and "\n" not in line


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="configuration file not found"):
        load_batch_config(tmp_path / "none.toml")
    with pytest.raises(ConfigError, match="is a directory, expected a TOML file"):
        load_batch_config(tmp_path)

"""IngestOptions: checked on creation, picklable, the reader's keywords; progress in bytes."""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import Any

import pytest

from axlebox.errors import ConfigError, InputError
from axlebox.ingest import IngestOptions, read_ride


def test_defaults_are_the_readers() -> None:
    opts = IngestOptions()
    assert opts.is_default
    assert opts.read_kwargs() == {
        "mapping": None,
        "rate_hz": 150.0,
        "time_source": "header",
        "max_gap_s": 0.05,
        "strict": False,
        "lenient": False,
        "require": (),
    }


def test_picklable_and_round_trips(tmp_path: Path) -> None:
    opts = IngestOptions(
        mapping=str(tmp_path / "m.toml"), rate_hz=100, strict=True, require=["/a", "/b"]
    )
    assert opts.mapping == tmp_path / "m.toml" and opts.require == ("/a", "/b")
    assert pickle.loads(pickle.dumps(opts)) == opts
    assert IngestOptions.from_dict(opts.to_dict()) == opts
    assert not opts.is_default
    assert opts.replace(rate_hz=150.0, strict=False, require=(), mapping=None).is_default


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"rate_hz": 0}, "rate_hz must be from 1 to 10000, got 0"),
        ({"rate_hz": float("nan")}, "rate_hz must be from 1 to 10000, got nan"),
        ({"rate_hz": "150"}, "rate_hz must be a number, got '150'"),
        ({"rate_hz": True}, "rate_hz must be a number, got True"),
        ({"max_gap_s": -1.0}, "max_gap_s must be from 0 to 3600, got -1.0"),
        ({"time_source": "gps"}, "time_source must be one of header, publish_time, log_time"),
        ({"strict": True, "lenient": True}, "strict and lenient exclude each other"),
        ({"strict": 1}, "strict must be true or false, got 1"),
        ({"require": "/a"}, "require must be a list of topic names, got '/a'"),
        ({"require": ("",)}, "require must be a list of topic names"),
        ({"mapping": 3}, "mapping must be a path, got 3"),
    ],
)
def test_bad_options(kwargs: dict[str, Any], message: str) -> None:
    with pytest.raises(InputError, match=message.replace("(", r"\(")):
        IngestOptions(**kwargs)


def test_from_dict_names_where_and_the_key() -> None:
    with pytest.raises(ConfigError, match=r"^x.toml: \[ingest\]: unknown key 'rate'"):
        IngestOptions.from_dict({"rate": 1}, where="x.toml: [ingest]")
    with pytest.raises(ConfigError, match=r"^here: rate_hz must be a number"):
        IngestOptions.from_dict({"rate_hz": "1"}, where="here")


def test_rules_load_and_check_the_mapping(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="mapping file not found"):
        IngestOptions(mapping=tmp_path / "none.toml").rules()
    (tmp_path / "m.toml").write_text('[mapping]\nignore = ["/rosout"]\n')
    assert "/rosout" in IngestOptions(mapping=tmp_path / "m.toml").rules().ignore


def test_read_ride_reports_bytes_read(small_ride: Path) -> None:
    seen: list[tuple[int, int]] = []
    size = small_ride.stat().st_size
    plain = read_ride(small_ride)
    table = read_ride(small_ride, progress=lambda n, total: seen.append((n, total)))
    assert len(seen) >= 2 and all(total == size for _, total in seen)
    assert [n for n, _ in seen] == sorted(n for n, _ in seen) and seen[-1] == (size, size)
    assert 0 < seen[0][0] < size  # reported along the way, not only at the end
    assert table.signals.keys() == plain.signals.keys()

"""The ride-table contract is checked where a file enters any stage: a one-line error, never a
table that silently means something else (reversed, jittered or mislabelled time, text columns,
NaN marked valid, metadata of the wrong type)."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from types import MappingProxyType

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from axlebox.cli import cli
from axlebox.ingest import IngestError, RideTable, read_ride_table

RATE = 150.0
T0 = 1_767_258_000_000_000_000


def _good(n: int = 300) -> pa.Table:
    t = T0 + np.rint(np.arange(n) * 1e9 / RATE).astype(np.int64)
    acc = np.sin(np.arange(n) / 7.0)
    meta = {
        "schema": "axlebox.ride_table",
        "schema_version": 1,
        "rate_hz": RATE,
        "vehicle": "v1",
        "ride_id": "r1",
        "units": {"axlebox_fl.acc.z": "m/s^2"},
    }
    table = RideTable(
        time=t,
        distance=np.arange(n) * 0.1,
        signals=MappingProxyType({"axlebox_fl.acc.z": acc}),
        valid=MappingProxyType({"axlebox_fl.acc.z": np.ones(n, bool)}),
        units=MappingProxyType({"axlebox_fl.acc.z": "m/s^2"}),
        rate_hz=RATE,
        meta=MappingProxyType(meta),
    )
    return table.to_arrow()


def _with_meta(table: pa.Table, **changes: object) -> pa.Table:
    meta = json.loads(table.schema.metadata[b"axlebox"])
    meta.update(changes)
    return table.replace_schema_metadata({b"axlebox": json.dumps(meta).encode()})


def _set(table: pa.Table, name: str, values: pa.Array) -> pa.Table:
    i = table.schema.get_field_index(name)
    return table.set_column(i, pa.field(name, values.type), values)


def _time(table: pa.Table, ns: np.ndarray) -> pa.Table:
    return _set(table, "time", pa.array(ns, pa.timestamp("ns", "UTC")))


def _ns(table: pa.Table) -> np.ndarray:
    return np.asarray(table.column("time").cast(pa.int64()).to_numpy())


MUTATIONS: list[tuple[str, Callable[[pa.Table], pa.Table], str]] = [
    ("reversed time", lambda t: _time(t, _ns(t)[::-1].copy()), "'time' is not uniform at 150 Hz"),
    ("constant time", lambda t: _time(t, np.full(t.num_rows, T0)), "'time' is not uniform"),
    (
        "jittered time",
        lambda t: _time(
            t, _ns(t) + np.random.default_rng(0).integers(-200_000, 200_000, t.num_rows)
        ),
        "'time' is not uniform",
    ),
    (
        "100 Hz labelled 150 Hz",
        lambda t: _time(t, T0 + np.arange(t.num_rows, dtype=np.int64) * 10_000_000),
        "step 10000000 ns at row 1, expected 6666667 ns",
    ),
    (
        "null in time",
        lambda t: _set(
            t, "time", pa.array([None, *_ns(t)[1:].tolist()], pa.timestamp("ns", "UTC"))
        ),
        "'time' has 1 null values",
    ),
    ("time as float", lambda t: _set(t, "time", pa.array(_ns(t) * 1e-9)), "must be a timestamp"),
    ("no rows", lambda t: t.slice(0, 0), "has 0 rows; a ride needs at least 2"),
    ("one row", lambda t: t.slice(0, 1), "has 1 rows; a ride needs at least 2"),
    (
        "string signal",
        lambda t: _set(t, "axlebox_fl.acc.z", pa.array(["x"] * t.num_rows)),
        "column 'axlebox_fl.acc.z' must be numeric, got string",
    ),
    (
        "list signal",
        lambda t: _set(t, "axlebox_fl.acc.z", pa.array([[1.0]] * t.num_rows)),
        "must be numeric, got list<",
    ),
    (
        "NaN marked valid",
        lambda t: _set(t, "axlebox_fl.acc.z", pa.array(np.full(t.num_rows, np.nan))),
        "holds 300 NaN or infinite values marked valid",
    ),
    (
        "metadata a list",
        lambda t: t.replace_schema_metadata({b"axlebox": b"[1, 2]"}),
        "metadata must be a JSON object",
    ),
    ("rate NaN", lambda t: _with_meta(t, rate_hz=float("nan")), "rate_hz must be 0 < Hz <= 10000"),
    ("rate text", lambda t: _with_meta(t, rate_hz="150"), "rate_hz must be 0 < Hz <= 10000"),
    ("rate missing", lambda t: _with_meta(t, rate_hz=None), "rate_hz must be 0 < Hz <= 10000"),
    ("ride id a list", lambda t: _with_meta(t, ride_id=["a"]), "'ride_id' must be str, got list"),
    ("units a string", lambda t: _with_meta(t, units="m"), "'units' must be dict, got str"),
]


def test_the_good_table_reads(tmp_path: Path) -> None:
    pq.write_table(_good(), tmp_path / "good.parquet")
    table = read_ride_table(tmp_path / "good.parquet")
    assert len(table) == 300 and table.rate_hz == RATE


@pytest.mark.parametrize(("what", "mutate", "message"), MUTATIONS, ids=[m[0] for m in MUTATIONS])
def test_contract_breaches_are_one_line_errors(
    what: str, mutate: Callable[[pa.Table], pa.Table], message: str, tmp_path: Path
) -> None:
    path = tmp_path / "bad.parquet"
    pq.write_table(mutate(_good()), path)
    with pytest.raises(IngestError, match=message) as info:
        read_ride_table(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize(
    "verb",
    [
        ["fit", "{bad}", "{bad}", "--input", "ws1_left.force.z", "--out", "{tmp}/m.json"],
        ["export", "{bad}", "--out", "{tmp}/d"],
        ["viz", "{bad}", "--out", "{tmp}/v"],
    ],
    ids=lambda v: v[0],
)
def test_every_stage_refuses_a_reversed_table(verb: list[str], tmp_path: Path) -> None:
    bad = tmp_path / "bad.parquet"
    pq.write_table(_time(_good(), _ns(_good())[::-1].copy()), bad)
    args = [a.format(bad=bad, tmp=tmp_path) for a in verb]
    res = CliRunner().invoke(cli, args)
    assert res.exit_code == 1, res.output
    assert res.stderr == (
        f"axlebox: error: {bad}: ride table 'time' is not uniform at 150 Hz: step -6666666 ns "
        "at row 1, expected 6666667 ns\n"
    )
    assert [p.name for p in tmp_path.iterdir()] == ["bad.parquet"]


@pytest.mark.parametrize("n", [0, 1, 7, 8, 9, 1001])
def test_arrow_column_is_pa_array_without_pandas(n):
    """The zero-copy column builder gives what ``pa.array(values, mask=~valid)`` gives —
    values, nulls (bit order at every length modulo 8), NaN kept as a value where valid."""
    import pyarrow as pa

    from axlebox.ingest.table import arrow_column

    rng = np.random.default_rng(n)
    values = rng.standard_normal(n)
    values[::5] = np.nan
    valid = rng.random(n) > 0.3
    got = arrow_column(values, pa.float64(), valid)
    got.validate(full=True)
    want = pa.array(values, pa.float64(), mask=~valid)
    assert got.is_null().equals(want.is_null()) and got.null_count == n - valid.sum()
    np.testing.assert_array_equal(got.fill_null(0.5).to_numpy(), want.fill_null(0.5).to_numpy())
    stamps = rng.integers(0, 2**62, n)
    want = pa.array(stamps, pa.timestamp("ns", "UTC"))
    assert arrow_column(stamps, pa.timestamp("ns", "UTC")).equals(want)
    assert arrow_column(values, pa.float64()).null_count == 0

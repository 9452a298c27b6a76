"""``axlebox export`` through the click runner: exit codes, messages, then the dataset itself."""

from __future__ import annotations

import json

import pandas as pd
import pytest
from click.testing import CliRunner

from axlebox.cli import cli


def test_export_reconstruction_tables_json(fleet, tmp_path):
    out = tmp_path / "ds"
    (recon,) = fleet.demo.reconstructions
    res = CliRunner().invoke(cli, ["export", str(recon), "--out", str(out), "--json"])
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout)
    (ride,) = summary["rides"]
    test_ride, line = fleet.ride_id(6), fleet.route_id(6)
    assert ride["ride_id"] == test_ride and ride["reconstructed"]
    assert ride["files"] == [
        str(out / d / f"vehicle=fals-01/date=2026-01-01/{test_ride}.parquet")
        for d in ("samples", "rides", "segments")
    ]
    assert summary["passes"] == [
        str(out / f"passes/route={line}/passes.parquet"),
        str(out / f"alignments/route={line}/alignments.parquet"),
    ]
    seg = pd.read_parquet(out / "segments")
    assert set(seg.band) == {"D1", "D2", "D3"} and seg[seg.band == "D1"].std_m.notna().any()


def test_export_ride_tables_and_mcap_with_a_model(fleet, tmp_path):
    out = tmp_path / "ds"
    table, mcap = fleet.demo.tables[0], fleet.demo.rides[1]
    res = CliRunner().invoke(
        cli,
        [
            "export",
            str(table),
            str(mcap),
            "--out",
            str(out),
            "--model",
            str(fleet.demo.model),
            "--segment-m",
            "25",
        ],
    )
    assert res.exit_code == 0, res.output
    assert res.stdout.splitlines()[-1] == f"wrote 2 rides and 2 pass files to {out}"
    rides = pd.read_parquet(out / "rides")
    assert sorted(rides.ride_id) == [fleet.ride_id(0), fleet.ride_id(1)]
    assert rides.reconstructed.all() and rides.model_sha256.notna().all()
    assert (pd.read_parquet(out / "segments").segment_length_m == 25.0).all()


def test_export_without_a_model_warns_that_segments_are_empty(fleet, tmp_path):
    out = tmp_path / "ds"
    table = fleet.demo.tables[0]
    res = CliRunner().invoke(cli, ["export", str(table), "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert (
        f"axlebox: warning: {table}: no reconstruction (give --model); its segments are empty"
        in res.stderr
    )
    assert len(pd.read_parquet(out / "segments")) == 0
    assert len(pd.read_parquet(out / "samples")) > 0


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["{tmp}/missing.parquet"], "axlebox: error: {tmp}/missing.parquet: file not found"),
        (
            ["{tmp}/notes.txt"],
            "axlebox: error: {tmp}/notes.txt: expected a ride table (.parquet) or a ride log "
            "(.mcap, .db3, .bag, or a rosbag2 bag directory)",
        ),
        (
            ["{table}", "--model", "{tmp}/none.json"],
            "axlebox: error: {tmp}/none.json: model file not found",
        ),
    ],
)
def test_export_errors_are_one_line(fleet, tmp_path, args, message):
    (tmp_path / "notes.txt").write_text("hello")
    fill = {"tmp": tmp_path, "table": fleet.demo.tables[0]}
    res = CliRunner().invoke(
        cli, ["export", *[a.format(**fill) for a in args], "--out", str(tmp_path / "ds")]
    )
    assert res.exit_code == 1
    assert res.stderr.strip().splitlines()[-1] == message.format(**fill)
    assert "Traceback" not in res.stderr


def test_export_usage_errors(tmp_path):
    res = CliRunner().invoke(
        cli, ["export", "x.parquet", "--out", str(tmp_path), "--segment-m", "0"]
    )
    assert res.exit_code == 2 and "--segment-m" in res.stderr
    res = CliRunner().invoke(cli, ["export", "x.parquet"])
    assert res.exit_code == 2 and "Missing option '--out'" in res.stderr

"""``axlebox viz`` through click's runner: exit codes, messages, the files it writes."""

import json

from click.testing import CliRunner

from axlebox.cli import cli
from tests.viz.rrd import read


def test_cli_viz_writes_one_recording_per_ride(demo, siso_model, tmp_path):
    (recon,) = demo.reconstructions
    rides = [str(recon), str(demo.tables[0])]
    res = CliRunner().invoke(
        cli, ["viz", *rides, "--out", str(tmp_path / "viz"), "--model", str(siso_model), "--json"]
    )
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout)
    outs = [r["output"] for r in summary["recordings"]]
    assert outs == [
        str(tmp_path / "viz" / f"{recon.stem}.rrd"),
        str(tmp_path / "viz" / f"{demo.tables[0].stem}.rrd"),
    ]
    info, entities = read(tmp_path / "viz" / f"{recon.stem}.rrd")
    assert info["recording_id"] == recon.stem and "/model/force/ws1_left/z/summary" in entities


def test_cli_viz_plain_output(tmp_path, demo):
    res = CliRunner().invoke(cli, ["viz", str(demo.tables[1]), "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert f"{demo.tables[1]} -> {tmp_path / demo.tables[1].stem}.rrd" in res.stdout


def test_cli_viz_errors_are_one_line(tmp_path, demo):
    res = CliRunner().invoke(cli, ["viz", str(tmp_path / "nope.parquet"), "--out", str(tmp_path)])
    assert res.exit_code == 1
    assert res.stderr == f"axlebox: error: {tmp_path / 'nope.parquet'}: ride file not found\n"
    res = CliRunner().invoke(
        cli,
        ["viz", str(demo.tables[0]), "--out", str(tmp_path), "--model", str(tmp_path / "m.json")],
    )
    assert res.exit_code == 1
    assert res.stderr == f"axlebox: error: {tmp_path / 'm.json'}: model file not found\n"
    res = CliRunner().invoke(cli, ["viz", "--out", str(tmp_path)])
    assert res.exit_code == 2 and "Missing argument 'RIDES...'" in res.output

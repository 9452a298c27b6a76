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


def test_cli_viz_streams_without_out(tmp_path, demo):
    from axlebox.ingest import read_ride_table
    from tests.viz.server import read_saved, rerun_server

    src = demo.tables[1]
    with rerun_server(tmp_path) as server:
        res = CliRunner().invoke(cli, ["viz", str(src), "--connect", server.url, "--json"])
        saved = server.stop()
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout) == {
        "recordings": [{"source": str(src), "output": None, "viewer": server.url}]
    }
    assert not list(tmp_path.rglob("*.rrd"))[1:]  # only the server's file
    table = read_ride_table(src)
    _, entities = read_saved(saved)[table.ride_id]
    assert entities["/force/ws1_left/z"].rows == len(table)


def test_cli_viz_connect_and_out_both(tmp_path, demo):
    from tests.viz.server import read_saved, rerun_server

    src = demo.tables[1]
    with rerun_server(tmp_path) as server:
        res = CliRunner().invoke(
            cli, ["viz", str(src), "--out", str(tmp_path / "v"), "--connect", server.url]
        )
        saved = server.stop()
    assert res.exit_code == 0, res.output
    out = tmp_path / "v" / f"{src.stem}.rrd"
    assert res.stdout == f"{src} -> {out} and {server.url}\n"
    _, from_file = read(out)
    (rid,) = [k for k in read_saved(saved) if k != "blueprints"]
    assert rid == read(out)[0]["recording_id"]
    assert set(read_saved(saved)[rid][1]) == set(from_file)


def test_cli_viz_stream_errors(tmp_path, demo):
    from tests.viz.server import free_port

    src = str(demo.tables[0])
    port = free_port()
    url = f"rerun+http://127.0.0.1:{port}/proxy"
    res = CliRunner().invoke(cli, ["viz", src, "--out", str(tmp_path / "v"), "--connect", url])
    assert res.exit_code == 1
    assert res.stderr == (
        f"axlebox: error: {url}: cannot connect to 127.0.0.1:{port} (connection refused); "
        "start one with `rerun` (a viewer) or `rerun --serve-grpc` (a server)\n"
    )
    assert not (tmp_path / "v").exists()  # checked before any file is written
    res = CliRunner().invoke(cli, ["viz", src, "--connect", "localhost:9876"])
    assert res.exit_code == 1
    assert res.stderr == (
        "axlebox: error: localhost:9876: not a Rerun viewer URL (scheme 'localhost'); "
        "expected rerun+http://HOST:PORT/proxy, e.g. rerun+http://127.0.0.1:9876/proxy\n"
    )
    res = CliRunner().invoke(cli, ["viz", src])
    assert res.exit_code == 2 and "give --out DIR, --connect URL or --spawn" in res.stderr
    res = CliRunner().invoke(cli, ["viz", src, "--spawn", "--connect", url])
    assert res.exit_code == 2 and "--connect and --spawn exclude each other" in res.stderr


def test_cli_viz_spawn_refuses_without_a_display(tmp_path, demo, monkeypatch):
    import socket

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with socket.socket() as s:  # keep 9876 busy-free: a viewer there would be used, not spawned
        if s.connect_ex(("127.0.0.1", 9876)) == 0:
            import pytest

            pytest.skip("something listens on 9876")
    res = CliRunner().invoke(cli, ["viz", str(demo.tables[0]), "--spawn"])
    assert res.exit_code == 1
    assert res.stderr.startswith("axlebox: error: --spawn needs a display to open the viewer on")
    assert res.stderr.count("\n") == 1

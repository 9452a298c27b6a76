"""``batch --viz-connect``: each ride done is streamed to a live Rerun server as well as
written; a viewer where nothing listens stops the batch before any ride (exit 2); a viewer
that fails later is a warning of the rides it missed, not a failure."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from axlebox.batch import RideTask, process_ride, run_batch
from axlebox.batch.manifest import ride_key
from axlebox.cli import cli
from axlebox.ingest import file_sha256
from axlebox.process.modelfile import load_model
from tests.batch.conftest import recorded_ride_id
from tests.viz.rrd import read
from tests.viz.server import free_port, read_saved, rerun_server


@pytest.mark.filterwarnings("ignore:RRD file has no footer")
def test_batch_streams_every_ride_it_writes(fleet: dict[str, Path], tmp_path: Path) -> None:
    two = sorted(fleet["rides"].glob("*.mcap"))[:2]
    out = tmp_path / "out"
    with rerun_server(tmp_path) as server:
        args = ["batch", *map(str, two), "--model", str(fleet["model"]), "--out", str(out)]
        res = CliRunner().invoke(cli, [*args, "--workers", "2", "--viz-connect", server.url])
        saved = server.stop()
    assert res.exit_code == 0, res.output
    assert f"note: streamed 2 of 2 rides done to {server.url}" in res.stdout
    report = json.loads((out / "report.json").read_text())
    assert [r["streamed_to"] for r in report["results"]] == [server.url, server.url]
    got = read_saved(saved)
    for ride in map(recorded_ride_id, two):
        file = out / f"viz/vehicle=fals-01/date=2026-01-01/{ride}.rrd"
        info, expected = read(file)  # --viz-connect writes the files too
        assert info["recording_id"] == ride
        _, streamed = got[ride]
        assert set(streamed) == set(expected)
        assert all(streamed[p].rows == e.rows for p, e in expected.items())
    assert len(got["blueprints"]) == 2


def test_nothing_listening_stops_the_batch_before_any_ride(
    fleet: dict[str, Path], tmp_path: Path
) -> None:
    url = f"rerun+http://127.0.0.1:{free_port()}/proxy"
    out = tmp_path / "out"
    args = ["batch", str(fleet["rides"]), "--model", str(fleet["model"]), "--out", str(out)]
    res = CliRunner().invoke(cli, [*args, "--viz-connect", url])
    port = url.split(":")[2].split("/")[0]
    assert res.exit_code == 2
    assert res.stderr == (
        f"axlebox: error: cannot stream the recordings: {url}: cannot connect to "
        f"127.0.0.1:{port} (connection refused); start one with `rerun` (a viewer) or "
        "`rerun --serve-grpc` (a server)\n"
    )
    assert not out.exists()
    res = CliRunner().invoke(cli, [*args, "--viz-connect", "http://127.0.0.1:9876"])
    assert res.exit_code == 2 and "not a Rerun viewer URL (scheme 'http')" in res.stderr


def test_a_viewer_gone_mid_batch_is_a_warning_of_the_ride(
    fleet: dict[str, Path], tmp_path: Path
) -> None:
    src = sorted(fleet["rides"].glob("*.mcap"))[0]
    model = load_model(fleet["model"])
    sha = file_sha256(src)
    url = f"rerun+http://127.0.0.1:{free_port()}/proxy"
    task = RideTask(
        source=str(src),
        sha256=sha,
        key=ride_key(sha, model.sha256, "test", {}),
        vehicle="fals-01",
        date="2026-01-01",
        ride_id="fals-01-r000",
        name="vehicle=fals-01/date=2026-01-01/fals-01-r000",
        out_dir=str(tmp_path),
        model_path=str(fleet["model"]),
        model_sha256=model.sha256,
        export=False,
        viz=True,
        viz_connect=url,
    )
    first = process_ride(task)
    assert first.ok and first.streamed_to is None, first.error
    assert (tmp_path / f"viz/{task.name}.rrd").is_file()
    (warning,) = [w for w in first.warnings if "not streamed" in w]
    assert warning.startswith(f"AxleboxWarning: not streamed: {url}: cannot connect to")
    again = process_ride(task)  # the same worker does not try that viewer again
    assert again.ok and any("failed on an earlier ride of this worker" in w for w in again.warnings)


def test_run_batch_checks_the_viewer_first(fleet: dict[str, Path], tmp_path: Path) -> None:
    from axlebox.batch import BatchError

    url = f"rerun+http://127.0.0.1:{free_port()}/proxy"
    with pytest.raises(BatchError, match=r"^cannot stream the recordings: rerun\+http://"):
        run_batch([fleet["rides"]], fleet["model"], tmp_path / "out", viz_connect=url)

"""The batch end to end: failure isolation, resume, model change, kill, Dask, sanitising."""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from axlebox.batch import MANIFEST_NAME, BatchError, Manifest, RideTask, run_batch
from axlebox.ingest import file_sha256, read_ride_table
from axlebox.paths import safe_name
from axlebox.process.modelfile import load_model
from tests.batch.conftest import RIDES, recorded_ride_id, same_id_other_content

Tree = Callable[[Path], dict[str, bytes]]


def _manifest_lines(out: Path) -> list[dict[str, object]]:
    return [json.loads(line) for line in (out / MANIFEST_NAME).read_text().splitlines()]


def test_corrupt_rides_are_reported_and_the_rest_done(
    logs: Path, fleet: dict[str, Path], tmp_path: Path
) -> None:
    out = tmp_path / "out"
    report = run_batch([logs], fleet["model"], out, workers=2)
    assert (len(report.ok), len(report.failed), len(report.skipped)) == (RIDES, 2, 0)
    assert report.exit_code == 1
    errors = {Path(r.source).name: r.error or "" for r in report.failed}
    assert errors["junk.mcap"].startswith("NotMcapError: ")
    assert errors["overwritten.mcap"].startswith(("CrcMismatchError: ", "CorruptRecordError: "))
    assert all("\n" not in e for e in errors.values())
    assert not (out / "rides").exists()  # the samples file is the reconstruction table
    for r in report.ok:
        assert set(r.timings) >= {"ingest", "reconstruct", "export"}
        assert r.samples > 0 and r.messages > r.samples
        assert r.outputs[0].startswith("datasets/samples/")
        table = read_ride_table(out / r.outputs[0])
        assert any(n.startswith("recon.") for n in table.signals)
        assert table.meta["reconstruction"]["model_sha256"] == report.model_sha256
    d = json.loads((out / "report.json").read_text())
    assert d["rides"] == {"ok": RIDES, "failed": 2, "skipped": 0, "total": RIDES + 2}
    assert d["exit_code"] == 1 and len(d["failures"]) == 2
    assert d["samples"] == sum(r.samples for r in report.ok)
    assert "FAILED" in report.summary() and "junk.mcap" in report.summary()
    assert len(_manifest_lines(out)) == RIDES + 2


def test_rerun_skips_done_rides_and_a_new_model_redoes_them(
    logs: Path, fleet: dict[str, Path], tmp_path: Path, tree: Tree
) -> None:
    out = tmp_path / "out"
    first = run_batch([logs], fleet["model"], out, workers=2)
    before = tree(out)
    stamps = {p: (out / p).stat().st_mtime_ns for p in before}
    again = run_batch([logs], fleet["model"], out, workers=2)
    assert (len(again.ok), len(again.skipped), len(again.failed)) == (0, RIDES, 2)
    assert tree(out) == before
    assert {p: (out / p).stat().st_mtime_ns for p in before} == stamps  # not even rewritten
    changed = run_batch([logs], fleet["model_b"], out, workers=2)
    assert (len(changed.ok), len(changed.skipped)) == (RIDES, 0)
    assert changed.model_sha256 != first.model_sha256
    for r in changed.ok:
        meta = read_ride_table(out / r.outputs[0]).meta
        assert meta["reconstruction"]["model_sha256"] == changed.model_sha256
    # the manifest holds one line per key after compaction at the next start
    with Manifest(out) as m:
        assert len(m.entries) == 2 * RIDES + 2 * 2
    assert len(_manifest_lines(out)) == 2 * RIDES + 4


def test_deleted_output_is_redone(logs: Path, fleet: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "out"
    first = run_batch([logs / "day" / "*.mcap"], fleet["model"], out, workers=1)
    assert first.exit_code == 0
    (out / first.ok[0].outputs[0]).unlink()
    again = run_batch([logs / "day" / "*.mcap"], fleet["model"], out, workers=1)
    assert [r.source for r in again.ok] == [first.ok[0].source]


def test_kill_then_rerun_equals_a_clean_run(
    logs: Path, fleet: dict[str, Path], tmp_path: Path, tree: Tree
) -> None:
    clean = tmp_path / "clean"
    run_batch([logs], fleet["model"], clean, workers=1)
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "axlebox.cli", "batch", str(logs), "--model"]
    cmd += [str(fleet["model"]), "--out", str(out), "--workers", "1"]
    proc = subprocess.Popen(
        cmd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    try:
        deadline = time.monotonic() + 60
        samples = out / "datasets" / "samples"
        while not list(samples.rglob("*.parquet")) and time.monotonic() < deadline:
            time.sleep(0.02)
        assert proc.poll() is None, "the batch ended before it could be killed"
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the run and its pool workers, as a job kill does
        proc.wait()
    done_at_kill = sum(1 for e in _manifest_lines(out) if e["status"] == "ok")
    assert done_at_kill < RIDES
    # as a kill during an atomic write leaves it (and a torn manifest line)
    stray = next(samples.rglob("*.parquet")).parent / ".x.parquet.0123abcd.tmp"
    stray.write_bytes(b"PAR1 partial")
    with open(out / MANIFEST_NAME, "a") as f:
        f.write('{"key": "torn')
    report = run_batch([logs], fleet["model"], out, workers=1)
    assert len(report.ok) + len(report.skipped) == RIDES
    assert tree(out) == tree(clean)  # byte for byte, nothing partial, nothing twice
    leftovers = [p for p in out.rglob("*") if p.name.endswith(".tmp")]
    assert leftovers == []
    ok = [e for e in _manifest_lines(out) if e["status"] == "ok"]
    assert len({e["key"] for e in ok}) == len(ok) == RIDES


def test_dask_local_cluster_gives_the_same_outputs(
    logs: Path, fleet: dict[str, Path], tmp_path: Path, tree: Tree
) -> None:
    distributed = pytest.importorskip("distributed")
    pool_out = tmp_path / "pool"
    run_batch([logs], fleet["model"], pool_out, workers=2)
    dask_out = tmp_path / "dask"
    # worker processes, like a real cluster's: its nanny starts them with one BLAS thread, as
    # the pool does; threads of this process would use all cores, and sum in another order
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        report = run_batch([logs], fleet["model"], dask_out, scheduler=cluster.scheduler_address)
    assert report.engine.startswith("dask ")
    assert (len(report.ok), len(report.failed)) == (RIDES, 2)
    assert tree(dask_out) == tree(pool_out)


def test_unreachable_scheduler_is_a_batch_error(
    logs: Path, fleet: dict[str, Path], tmp_path: Path
) -> None:
    pytest.importorskip("distributed")
    with pytest.raises(
        BatchError, match=r"cannot reach the Dask scheduler at tcp://127\.0\.0\.1:9"
    ):
        run_batch(
            [logs],
            fleet["model"],
            tmp_path / "out",
            scheduler="tcp://127.0.0.1:9",
            connect_timeout_s=1.0,
        )
    assert not (tmp_path / "out").exists()  # refused before anything was written


def test_identifiers_from_files_cannot_escape(fleet: dict[str, Path], tmp_path: Path) -> None:
    from axlebox.sim import simulate_fleet

    nested = tmp_path / "logs" / "a" / "b"
    vehicle = "../../ev il"
    (path,) = simulate_fleet(nested, rides=1, seed=5, duration_s=3.0, vehicle_id=vehicle)
    assert path.parent == nested  # the metadata still holds the climbing ids
    out = tmp_path / "deep" / "out"
    report = run_batch([tmp_path / "logs"], fleet["model"], out, workers=1)
    assert len(report.ok) == 1
    written = [p for p in tmp_path.rglob("*") if p.is_file() and "logs" not in p.parts]
    assert written and all(out.resolve() in p.resolve().parents for p in written)
    v, r = safe_name(vehicle, what="v"), safe_name(recorded_ride_id(path), what="r")
    assert v.startswith("ev_il-") and r.startswith("ev_il-") and "-r000-" in r
    assert report.ok[0].outputs[0] == f"datasets/samples/vehicle={v}/date=2026-01-01/{r}.parquet"
    meta = read_ride_table(out / report.ok[0].outputs[0]).meta
    assert (meta["vehicle"], meta["ride_id"]) == (v, r)


def test_same_ride_id_from_two_files_gets_two_names(fleet: dict[str, Path], tmp_path: Path) -> None:
    src = sorted(fleet["rides"].glob("*.mcap"))[0]
    for d in ("a", "b"):
        (tmp_path / "logs" / d).mkdir(parents=True)
    (tmp_path / "logs" / "a" / src.name).write_bytes(src.read_bytes())
    other = bytearray(src.read_bytes())
    other[len(other) // 2] ^= 0xFF  # other content (a corrupt chunk), same metadata
    (tmp_path / "logs" / "b" / src.name).write_bytes(bytes(other))
    report = run_batch([tmp_path / "logs"], fleet["model"], tmp_path / "out", workers=1)
    names = sorted(r.name for r in report.results)
    assert names[0] == f"vehicle=fals-01/date=2026-01-01/{src.stem}"
    assert names[1].startswith(names[0] + "-") and len(names[1]) == len(names[0]) + 9


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"workers": 0}, "workers must be at least 1, got 0"),
        ({"retries": -1}, "retries must be at least 0, got -1"),
        ({"max_memory_gb": 0}, "max_memory_gb must be a number of GB in \\(0, 1e6\\], got 0"),
        (
            {"max_memory_gb": float("nan")},
            "max_memory_gb must be a number of GB in \\(0, 1e6\\], got nan",
        ),
        ({"max_memory_gb": 1e300}, "max_memory_gb must be a number of GB"),
    ],
)
def test_bad_options(
    kwargs: dict[str, object], match: str, logs: Path, fleet: dict[str, Path], tmp_path: Path
) -> None:
    with pytest.raises(BatchError, match=match):
        run_batch([logs], fleet["model"], tmp_path / "out", **kwargs)  # type: ignore[arg-type]


def test_viz_writes_one_recording_per_ride(fleet: dict[str, Path], tmp_path: Path) -> None:
    one = sorted(fleet["rides"].glob("*.mcap"))[:1]
    out = tmp_path / "out"
    report = run_batch(one, fleet["model"], out, workers=1, viz=True)
    assert report.exit_code == 0, report.summary()
    (r,) = report.ok
    assert "viz" in r.timings
    assert f"viz/vehicle=fals-01/date=2026-01-01/{one[0].stem}.rrd" in r.outputs
    assert (out / f"viz/vehicle=fals-01/date=2026-01-01/{one[0].stem}.rrd").stat().st_size > 0


def test_a_second_batch_on_the_same_directory_is_refused(
    logs: Path, fleet: dict[str, Path], tmp_path: Path
) -> None:
    out = tmp_path / "out"
    out.mkdir()
    with open(out / ".axlebox-batch.lock", "a") as fh:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
        with pytest.raises(BatchError, match="another batch is running on this directory"):
            run_batch([logs], fleet["model"], out, workers=1)


def test_a_torn_manifest_line_is_ignored(tmp_path: Path) -> None:
    (tmp_path / MANIFEST_NAME).write_text('{"key": "a", "source": "x"\n{"trunc')
    m = Manifest(tmp_path)
    assert m.entries == {} and m.torn_lines == 2


def test_export_outputs_are_in_the_manifest(
    logs: Path, fleet: dict[str, Path], tmp_path: Path
) -> None:
    out = tmp_path / "out"
    report = run_batch([logs / "day" / "*.mcap"], fleet["model"], out, workers=2)
    assert report.exit_code == 0
    for r in report.ok:
        assert any(o.startswith("datasets/") for o in r.outputs)
        assert all((out / o).is_file() for o in r.outputs)


def test_the_batch_process_leaves_the_numerics_to_its_workers(
    logs: Path, fleet: dict[str, Path], tmp_path: Path
) -> None:
    """The model check and the pass tables run in a worker of the forkserver, which has the
    stages imported: the batch process itself imports neither scipy nor numba (~1 s)."""
    import subprocess
    import sys

    code = (
        "import sys; from axlebox.batch import run_batch; "
        f"r = run_batch([{str(logs / 'day' / '*.mcap')!r}], {str(fleet['model'])!r}, "
        f"{str(tmp_path / 'out')!r}, workers=1); "
        "print(r.exit_code, sorted(m for m in ('scipy', 'numba', 'axlebox.process') "
        "if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "0 []"


def test_a_bad_model_file_stops_the_batch_before_any_ride(logs: Path, tmp_path: Path) -> None:
    """Checked in a worker, the model's error is the batch's, before any ride runs."""
    from axlebox.errors import ConfigError

    bad = tmp_path / "model.json"
    bad.write_text('{"schema": "axlebox.model", "schema_version": 99}')
    with pytest.raises(ConfigError, match="model schema version 99 is not supported"):
        run_batch([logs / "day" / "*.mcap"], bad, tmp_path / "out", workers=1)
    assert not (tmp_path / "out" / MANIFEST_NAME).exists() or not _manifest_lines(tmp_path / "out")


def test_a_failing_dataset_step_fails_the_batch_but_keeps_the_rides(
    logs: Path, fleet: dict[str, Path], tmp_path: Path
) -> None:
    """The step runs in a batch worker: it is made to fail there, by a file in the rides
    dataset that is not Parquet (another ride's: the batch's own rides do not read it)."""
    out = tmp_path / "out"
    junk = out / "datasets" / "rides" / "vehicle=other" / "date=2000-01-01" / "junk.parquet"
    junk.parent.mkdir(parents=True)
    junk.write_text("not parquet")
    with pytest.raises(
        BatchError, match=r"updating the multi-pass tables failed: DataError: .*cannot read"
    ):
        run_batch([logs / "day" / "*.mcap"], fleet["model"], out, workers=1)
    report = json.loads((out / "report.json").read_text())
    assert report["rides"]["ok"] == RIDES
    assert report["exit_code"] == 2 and report["error"].startswith("updating the multi-pass")
    assert sum(1 for e in _manifest_lines(out) if e["status"] == "ok") == RIDES


def test_the_batch_leaves_the_pass_tables_of_routes_it_did_not_touch(
    logs: Path, fleet: dict[str, Path], tmp_path: Path
) -> None:
    """A route of earlier nights that tonight's rides do not add to is not read again."""
    from axlebox.export import export_rides
    from tests.export.conftest import T0, make_ride, random_profile

    out = tmp_path / "out"
    base = random_profile(5)
    earlier = [
        make_ride(base, ride_id=f"old-{k}", duration_s=20.0, start_ns=T0 + k) for k in (0, 1)
    ]
    export_rides(earlier, out / "datasets")
    tables = sorted((out / "datasets").glob("*/route=route-a/*.parquet"))
    assert len(tables) == 2
    stamps = [p.stat().st_mtime_ns for p in tables]
    report = run_batch([logs / "day" / "*.mcap"], fleet["model"], out, workers=1)
    assert report.exit_code == 0 and len(report.ok) == RIDES
    assert [p.stat().st_mtime_ns for p in tables] == stamps
    assert "multi-pass tables: 0 files" in " ".join(report.notes)
    # the route gets a new pass: its tables are rebuilt by the next batch
    export_rides(
        [make_ride(base, ride_id="old-2", duration_s=20.0, start_ns=T0 + 2)],
        out / "datasets",
        passes=False,
    )
    run_batch([logs / "day" / "*.mcap"], fleet["model"], out, workers=1)
    assert all(p.stat().st_mtime_ns != t for p, t in zip(tables, stamps, strict=True))


def _task(path: Path, i: int, fleet: dict[str, Path], tmp_path: Path) -> RideTask:
    return RideTask(
        source=str(path),
        sha256=file_sha256(path),
        key=f"k{i}",
        vehicle="v",
        date="d",
        ride_id=path.stem,
        name=f"vehicle=v/date=d/{path.stem}",
        out_dir=str(tmp_path / "out"),
        model_path=str(fleet["model"]),
        model_sha256=load_model(fleet["model"]).sha256,
        export=False,
    )


def test_a_dying_worker_fails_its_ride_only(fleet: dict[str, Path], tmp_path: Path) -> None:
    from axlebox.batch.run import _pool_results
    from tests.batch.helpers import die_on_killer

    good = sorted(fleet["rides"].glob("*.mcap"))[:2]
    killer = tmp_path / "killer.mcap"
    killer.write_bytes(good[0].read_bytes())
    tasks = [_task(p, i, fleet, tmp_path) for i, p in enumerate([good[0], killer, good[1]])]
    results = {Path(r.source).name: r for r in _pool_results(tasks, 2, 1, die_on_killer)}
    assert len(results) == 3
    assert results["killer.mcap"].error == (
        "WorkerLost: the worker process died 2 times running this ride alone "
        "(killed, out of memory or crashed)"
    )
    assert results[good[0].name].ok and results[good[1].name].ok


def test_a_lost_dask_worker_fails_its_ride_only(fleet: dict[str, Path], tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    import dask

    from axlebox.batch.run import _dask_results
    from tests.batch.helpers import die_on_killer

    good = sorted(fleet["rides"].glob("*.mcap"))[0]
    killer = tmp_path / "killer.mcap"
    killer.write_bytes(good.read_bytes())
    tasks = [_task(p, i, fleet, tmp_path) for i, p in enumerate([good, killer])]
    with (
        # one task at a time on the worker: a ride queued behind the killer must not be on the
        # worker when it dies (it would be counted as suspicious too, and fail by chance)
        dask.config.set(
            {
                "distributed.scheduler.allowed-failures": 1,
                "distributed.scheduler.worker-saturation": 1.0,
            }
        ),
        distributed.LocalCluster(
            n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster, set_as_default=False) as client,
    ):
        results = {Path(r.source).name: r for r in _dask_results(tasks, client, 0, die_on_killer)}
    assert results[good.name].ok
    assert (results["killer.mcap"].error or "").startswith("WorkerLost: KilledWorker: ")


def test_a_changed_ride_is_redone(fleet: dict[str, Path], tmp_path: Path) -> None:
    logs = tmp_path / "logs"
    logs.mkdir()
    for p in sorted(fleet["rides"].glob("*.mcap"))[:2]:
        (logs / p.name).write_bytes(p.read_bytes())
    out = tmp_path / "out"
    first = run_batch([logs], fleet["model"], out, workers=1)
    assert len(first.ok) == 2
    (tmp_path / "new").mkdir()
    first_log = sorted(logs.glob("*.mcap"))[0]
    new = same_id_other_content(first_log, tmp_path / "new")
    target = logs / new.name  # the same ride id, other content
    before = (out / first.ok[0].outputs[0]).read_bytes()
    target.write_bytes(new.read_bytes())
    again = run_batch([logs], fleet["model"], out, workers=1)
    assert [Path(r.source).name for r in again.ok] == [new.name]
    assert len(again.skipped) == 1
    assert (out / again.ok[0].outputs[0]).read_bytes() != before


def test_two_copies_of_one_ride_are_done_once(fleet: dict[str, Path], tmp_path: Path) -> None:
    src = sorted(fleet["rides"].glob("*.mcap"))[0]
    for d in ("a", "b"):
        (tmp_path / "logs" / d).mkdir(parents=True)
        (tmp_path / "logs" / d / src.name).write_bytes(src.read_bytes())
    report = run_batch([tmp_path / "logs"], fleet["model"], tmp_path / "out", workers=1)
    assert [Path(r.source).parent.name for r in report.ok] == ["a"]
    assert [Path(s).parent.name for s in report.skipped] == ["b"]


def test_a_bug_in_a_stage_is_a_one_line_internal_error(
    fleet: dict[str, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from axlebox.batch import process_ride

    def broken(*args: object, **kwargs: object) -> None:
        raise TypeError("reconstruct_ride() got an unexpected keyword argument 'x'")

    monkeypatch.setattr("axlebox.process.reconstruct.reconstruct_ride", broken)
    ride = sorted(fleet["rides"].glob("*.mcap"))[0]
    result = process_ride(_task(ride, 0, fleet, tmp_path))
    assert result.status == "failed"
    assert result.error == (
        "internal error: TypeError: reconstruct_ride() got an unexpected keyword argument 'x'"
    )


def test_no_output_is_written_through_a_symlink_in_the_output_tree(
    fleet: dict[str, Path], tmp_path: Path
) -> None:
    one = sorted(fleet["rides"].glob("*.mcap"))[:1]
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    out = tmp_path / "out"
    out.mkdir()
    (out / "rides").symlink_to(elsewhere)
    with pytest.raises(BatchError, match=r"out/rides is a symbolic link inside the output dir"):
        run_batch(one, fleet["model"], out, workers=1)
    assert list(elsewhere.iterdir()) == []
    # deeper links fail the ride that meets them, alone
    (out / "rides").unlink()
    (out / "rides" / "vehicle=fals-01").parent.mkdir()
    (out / "rides" / "vehicle=fals-01").symlink_to(elsewhere)
    (out / "datasets").mkdir()
    (out / "datasets" / "samples").symlink_to(elsewhere)
    report = run_batch(one, fleet["model"], out, workers=1)
    (failed,) = report.failed
    assert (failed.error or "").startswith("InputError: refusing to write ")
    assert "vehicle=fals-01 is a symbolic link inside the output directory" in (failed.error or "")
    (out / "rides" / "vehicle=fals-01").unlink()
    report = run_batch(one, fleet["model"], out, workers=1)
    (failed,) = report.failed
    assert "samples is a symbolic link inside the output directory" in (failed.error or "")
    assert list(elsewhere.iterdir()) == []


def _rows(out: Path, dataset: str) -> int:
    import pyarrow.dataset as ds

    return ds.dataset(
        out / "datasets" / dataset, format="parquet", partitioning="hive"
    ).count_rows()


def test_the_same_ride_id_from_another_log_in_a_later_run_overwrites_nothing(
    fleet: dict[str, Path], tmp_path: Path, tree: Tree
) -> None:
    first = sorted(fleet["rides"].glob("*.mcap"))[0]
    (tmp_path / "day2").mkdir()
    other = same_id_other_content(first, tmp_path / "day2")
    assert other.name == first.name  # the same vehicle and ride id, other content
    out = tmp_path / "out"
    a = run_batch([first], fleet["model"], out, workers=1)
    kept = tree(out)
    b = run_batch([other], fleet["model"], out, workers=1)
    assert a.exit_code == b.exit_code == 0
    assert b.ok[0].name == f"{a.ok[0].name}-{file_sha256(other)[:8]}"
    assert set(a.ok[0].outputs).isdisjoint(b.ok[0].outputs)
    assert {p: (out / p).read_bytes() for p in kept} == kept  # nothing of the first replaced
    (note,) = [n for n in b.notes if "is taken by" in n]
    assert note.startswith(f"{other}: ride id {first.stem} of vehicle fals-01 is taken by {first}")
    assert _rows(out, "rides") == 2
    again = run_batch([first, other], fleet["model"], out, workers=1)  # stable names
    assert len(again.skipped) == 2 and not [n for n in again.notes if "is taken by" in n]


def test_the_same_ride_id_on_another_date_keeps_both_date_partitions(
    fleet: dict[str, Path], tmp_path: Path
) -> None:
    first = sorted(fleet["rides"].glob("*.mcap"))[0]
    (tmp_path / "d2").mkdir()
    nextday = same_id_other_content(first, tmp_path / "d2", days=1)
    out = tmp_path / "out"
    a = run_batch([first], fleet["model"], out, workers=1)
    b = run_batch([nextday], fleet["model"], out, workers=1)
    assert a.ok[0].name == f"vehicle=fals-01/date=2026-01-01/{first.stem}"
    assert b.ok[0].name.startswith(f"vehicle=fals-01/date=2026-01-02/{first.stem}-")
    assert all((out / o).is_file() for r in (a, b) for o in r.ok[0].outputs)
    dates = {p.parent.name for p in (out / "datasets" / "samples").rglob("*.parquet")}
    assert dates == {"date=2026-01-01", "date=2026-01-02"}
    assert _rows(out, "rides") == 2


def _change_in_place(path: Path) -> None:
    """Other bytes, same size, the modification time set back to what it was."""
    st = path.stat()
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns))


def _one_log(fleet: dict[str, Path], tmp_path: Path, mtime_s: float) -> Path:
    log = tmp_path / "logs" / "r.mcap"
    log.parent.mkdir()
    log.write_bytes(sorted(fleet["rides"].glob("*.mcap"))[0].read_bytes())
    os.utime(log, (mtime_s, mtime_s))
    return log


def test_verify_finds_a_log_changed_in_place_with_its_mtime_set_back(
    fleet: dict[str, Path], tmp_path: Path
) -> None:
    log = _one_log(fleet, tmp_path, time.time() - 3600)  # written an hour ago
    out = tmp_path / "out"
    assert len(run_batch([log], fleet["model"], out, workers=1).ok) == 1
    _change_in_place(log)
    cheap = run_batch([log], fleet["model"], out, workers=1)
    assert cheap.skipped == (str(log),)  # as documented: size + mtime are trusted
    verified = run_batch([log], fleet["model"], out, workers=1, verify=True)
    assert [r.source for r in verified.results] == [str(log)] and not verified.skipped
    assert "verify: hashed all 1 logs" in verified.notes


def test_a_log_younger_than_its_hash_is_always_hashed(
    fleet: dict[str, Path], tmp_path: Path
) -> None:
    log = _one_log(fleet, tmp_path, time.time() + 3600)  # stamped in the future
    out = tmp_path / "out"
    assert len(run_batch([log], fleet["model"], out, workers=1).ok) == 1
    _change_in_place(log)
    again = run_batch([log], fleet["model"], out, workers=1)
    assert [r.source for r in again.results] == [str(log)] and not again.skipped


def test_a_retried_ride_has_one_manifest_line_at_every_instant(
    logs: Path, fleet: dict[str, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import axlebox.batch.run

    bad = [logs / "day" / "bad"]
    out = tmp_path / "out"
    run_batch(bad, fleet["model"], out, workers=1)
    first = _manifest_lines(out)
    assert len(first) == 2 and all(e["status"] == "failed" for e in first)
    run_batch(bad, fleet["model"], out, workers=1)  # retried: failed again
    lines = _manifest_lines(out)
    assert len(lines) == len({e["key"] for e in lines}) == 2
    assert {e["key"] for e in lines} == {e["key"] for e in first}

    def killed(*args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt  # the run dies once it has planned and rewritten the manifest

    monkeypatch.setattr(axlebox.batch.run, "_pool_results", killed)
    with pytest.raises(KeyboardInterrupt):
        run_batch(bad, fleet["model"], out, workers=1)
    assert _manifest_lines(out) == []  # the rides being redone have no line, none has two
    monkeypatch.undo()
    run_batch(bad, fleet["model"], out, workers=1)
    assert len(_manifest_lines(out)) == 2


def test_the_batch_does_not_write_over_its_inputs(fleet: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "out"
    run_batch(sorted(fleet["rides"].glob("*.mcap"))[:1], fleet["model"], out, workers=1)
    manifest = (out / MANIFEST_NAME).read_bytes()
    with pytest.raises(BatchError, match=r"manifest\.jsonl: would write over the input .*manif"):
        run_batch([out / MANIFEST_NAME], fleet["model"], out, workers=1)
    assert (out / MANIFEST_NAME).read_bytes() == manifest


def _children() -> dict[int, list[int]]:
    """ppid → pids, from /proc."""
    kids: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if fields[0] != "Z":  # a zombie has exited
            kids.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    return kids


def _descendants(pid: int) -> set[int]:
    kids, found, todo = _children(), set(), [pid]
    while todo:
        for k in kids.get(todo.pop(), []):
            found.add(k)
            todo.append(k)
    return found


def _alive(pids: set[int]) -> set[int]:
    living = {p for ps in _children().values() for p in ps}
    return pids & living


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_kill_9_of_the_batch_takes_its_forkserver_and_workers_with_it(
    logs: Path, fleet: dict[str, Path], tmp_path: Path
) -> None:
    cmd = [sys.executable, "-m", "axlebox.cli", "batch", str(logs / "day"), "--model"]
    cmd += [str(fleet["model"]), "--out", str(tmp_path / "out"), "--workers", "2"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    family: set[int] = set()
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:  # until the forkserver has forked the ride workers
            family = _descendants(proc.pid)
            if len(family - set(_children().get(proc.pid, []))) >= 2:
                break
            time.sleep(0.05)
        assert proc.poll() is None, "the batch ended before it could be killed"
        family = _descendants(proc.pid)
        assert len(family) >= 4  # resource tracker, forkserver, two workers
        os.kill(proc.pid, signal.SIGKILL)  # the batch alone, as the OOM killer would
        proc.wait()
        deadline = time.monotonic() + 10
        while _alive(family) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert _alive(family) == set()
    finally:
        for pid in _alive(family):
            os.kill(pid, signal.SIGKILL)
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_the_report_counts_rides_outside_the_models_domain(
    fleet: dict[str, Path], tmp_path: Path
) -> None:
    from axlebox.sim import simulate_fleet
    from axlebox.vehicle import builtin_vehicle

    logs = tmp_path / "logs"
    logs.mkdir()
    shutil.copy(sorted(fleet["rides"].glob("*.mcap"))[0], logs / "a.mcap")
    (loaded,) = simulate_fleet(
        logs,
        rides=1,
        seed=9,
        duration_s=5.0,
        vehicle=builtin_vehicle("y25-loaded"),
        vehicle_id="heavy",
    )
    report = run_batch([logs], fleet["model"], tmp_path / "out", workers=1)
    assert len(report.ok) == 2
    d = report.to_dict()
    assert d["outside_domain"] == 1
    (heavy,) = [r for r in report.ok if r.source == str(loaded)]
    assert set(heavy.outside_domain) == {"ws1_left.force.z", "ws1_left.force.y"}
    assert "1 rides outside the model's identification domain" in report.summary()


def test_the_samples_file_is_the_reconstruction_table_and_no_stale_copy_stays(
    fleet: dict[str, Path], tmp_path: Path
) -> None:
    """The batch writes each ride once: its samples file reads back as the reconstruction
    table ``reconstruct_ride`` gives (values, validity, units, metadata); a ``rides/`` table
    an earlier version left for the ride is removed, not left stale beside it; without the
    export the table is written to ``rides/``."""
    from axlebox.ingest import read_ride
    from axlebox.process.reconstruct import reconstruct_ride

    one = sorted(fleet["rides"].glob("*.mcap"))[:1]
    out = tmp_path / "out"
    first = run_batch(one, fleet["model"], out, workers=1, export=False)
    (rel,) = [o for o in first.ok[0].outputs if o.startswith("rides/")]
    old = out / rel
    assert read_ride_table(old).signals
    report = run_batch(one, fleet["model"], out, workers=1)  # export: other options, redone
    (done,) = report.ok
    assert not old.exists()
    got = read_ride_table(out / done.outputs[0])
    want = reconstruct_ride(read_ride(one[0]), load_model(fleet["model"]))
    assert sorted(got.signals) == sorted(want.signals)
    for name in want.signals:
        assert (got.valid[name] == want.valid[name]).all(), name
        assert got.units[name] == want.units[name]
        ok = want.valid[name]
        # the worker's BLAS runs on one thread, this process's on several: last bits differ
        scale = float(np.max(np.abs(want.signals[name][ok]), initial=0.0))
        np.testing.assert_allclose(
            got.signals[name][ok], want.signals[name][ok], rtol=1e-12, atol=1e-12 * scale
        )
    assert got.meta["reconstruction"]["model_sha256"] == want.meta["reconstruction"]["model_sha256"]
    assert got.meta["ingest_report"]["samples"] == want.meta["ingest_report"]["samples"]

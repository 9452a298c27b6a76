"""``axlebox batch`` through click's runner: exit codes, messages, then the result."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from click.testing import CliRunner

from axlebox.cli import cli
from tests.batch.conftest import RIDES


def _run(*args: object) -> tuple[int, str, str]:
    res = CliRunner().invoke(cli, ["batch", *map(str, args)])
    return res.exit_code, res.stdout, res.stderr


def test_some_failed_exit_1_then_rerun(logs: Path, fleet: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "out"
    code, stdout, stderr = _run(logs, "--model", fleet["model"], "--out", out, "--workers", "2")
    assert code == 1, stderr
    assert stdout.startswith(f"batch: {RIDES} ok, 2 failed, 0 skipped (of {RIDES + 2})")
    assert "FAILED " in stdout and "junk.mcap: NotMcapError: " in stdout
    assert f"batch {RIDES + 2}/{RIDES + 2} " in stderr  # plain progress lines off a terminal
    assert "junk.mcap FAILED" in stderr
    code, stdout, _ = _run(logs, "--model", fleet["model"], "--out", out, "--json")
    assert code == 1
    report = json.loads(stdout)
    assert report["rides"] == {"ok": 0, "failed": 2, "skipped": RIDES, "total": RIDES + 2}
    assert report["exit_code"] == 1


def test_all_ok_exit_0(fleet: dict[str, Path], tmp_path: Path) -> None:
    one = sorted(fleet["rides"].glob("*.mcap"))[0]
    code, stdout, stderr = _run(one, "--model", fleet["model"], "--out", tmp_path / "o")
    assert code == 0, stderr
    assert stdout.startswith("batch: 1 ok, 0 failed, 0 skipped (of 1)")
    assert (tmp_path / "o" / "report.json").is_file()


def test_batch_failures_exit_2(fleet: dict[str, Path], tmp_path: Path) -> None:
    code, _, stderr = _run(tmp_path / "none", "--model", fleet["model"], "--out", tmp_path / "o")
    assert code == 2
    assert stderr == f"axlebox: error: {tmp_path / 'none'}: no such file or directory\n"
    code, _, stderr = _run(fleet["rides"], "--model", tmp_path / "m.json", "--out", tmp_path / "o")
    assert code == 2
    assert stderr == f"axlebox: error: {tmp_path / 'm.json'}: model file not found\n"


def test_usage_errors_exit_2(fleet: dict[str, Path], tmp_path: Path) -> None:
    code, _, stderr = _run(
        fleet["rides"], "--model", fleet["model"], "--out", tmp_path, "--workers", "0"
    )
    assert code == 2 and "--workers" in stderr
    code, _, stderr = _run("--model", fleet["model"], "--out", tmp_path)
    assert code == 2 and "Missing argument 'LOGS...'" in stderr


def test_an_empty_route_id_fails_its_log_alone(fleet: dict[str, Path], tmp_path: Path) -> None:
    from axlebox.sim import simulate_fleet

    (bad,) = simulate_fleet(
        tmp_path / "bad", rides=1, seed=7, duration_s=3.0, vehicle_id="v-bad", route_id=""
    )
    good = sorted(fleet["rides"].glob("*.mcap"))
    out = tmp_path / "out"
    code, stdout, stderr = _run(bad, good[0], "--model", fleet["model"], "--out", out)
    assert code == 1, stderr
    assert f"FAILED {bad}: InputError: ride {bad.stem}: its" in stdout
    assert "route id is empty" in stdout
    assert not list((out / "datasets").rglob(f"{bad.stem}.parquet"))  # nothing of it exported
    for later in good[1:3]:  # the output directory is not poisoned: later batches are fine
        code, stdout, stderr = _run(later, "--model", fleet["model"], "--out", out)
        assert code == 0, stdout + stderr


def test_verify_option_hashes_every_log(fleet: dict[str, Path], tmp_path: Path) -> None:
    one = sorted(fleet["rides"].glob("*.mcap"))[0]
    _run(one, "--model", fleet["model"], "--out", tmp_path / "o")
    code, stdout, stderr = _run(one, "--model", fleet["model"], "--out", tmp_path / "o", "--verify")
    assert code == 0, stderr
    assert "batch: 0 ok, 0 failed, 1 skipped (of 1)" in stdout
    assert "  note: verify: hashed all 1 logs" in stdout


#: Axle-box topics as another fleet names them (the built-in rules would map them to place
#: ``sensors``): the mapping file below makes them the standard signals again.
RENAMED = {f"/axlebox_{c}/imu": f"/sensors/box_{c}" for c in ("fl", "fr", "rl", "rr")}


def _renamed_copy(src: Path, dest: Path) -> Path:
    """``src`` rewritten by mcap's own Writer with the axle-box topics renamed."""
    from mcap.reader import make_reader
    from mcap.writer import Writer

    dest.parent.mkdir(parents=True, exist_ok=True)
    with open(src, "rb") as f, open(dest, "wb") as out:
        reader = make_reader(f)
        w = Writer(out)
        w.start(profile="ros2", library="renamed-copy")
        for m in reader.iter_metadata():
            w.add_metadata(m.name, dict(m.metadata))
        schemas: dict[int, int] = {}
        channels: dict[int, int] = {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if channel.id not in channels:
                if schema.id not in schemas:
                    sid = w.register_schema(schema.name, schema.encoding, schema.data)
                    schemas[schema.id] = sid
                channels[channel.id] = w.register_channel(
                    RENAMED.get(channel.topic, channel.topic),
                    channel.message_encoding,
                    schemas[schema.id],
                    dict(channel.metadata),
                )
            w.add_message(
                channels[channel.id],
                message.log_time,
                message.data,
                message.publish_time,
                message.sequence,
            )
        w.finish()
    return dest


def _mapping_file(path: Path) -> Path:
    entries = [
        f'[[signal]]\ntopic = "{topic}"\nfield = "linear_acceleration.{axis}"\n'
        f'name = "{old.split("/")[1]}.acc.{axis}"\nunit = "m/s^2"\n'
        for old, topic in RENAMED.items()
        for axis in "xyz"
    ]
    path.write_text("\n".join(entries))
    return path


def test_a_fleet_with_other_topic_names_runs_with_a_mapping(
    fleet: dict[str, Path], tmp_path: Path
) -> None:
    from axlebox.ingest import read_ride_table

    one = sorted(fleet["rides"].glob("*.mcap"))[0]
    renamed = _renamed_copy(one, tmp_path / "fleet-b" / one.name)
    mapping = _mapping_file(tmp_path / "fleet-b.toml")
    model = fleet["model"]
    code, stdout, _ = _run(renamed, "--model", model, "--out", tmp_path / "nomap", "-q")
    assert code == 1 and stdout == ""  # without the mapping: no axle-box signals
    failures = json.loads((tmp_path / "nomap" / "report.json").read_text())["failures"]
    assert "axlebox_f" in failures[0]["error"]
    code, _, stderr = _run(renamed, "--model", model, "--out", tmp_path / "b", "--map", mapping)
    assert code == 0, stderr
    code, _, stderr = _run(one, "--model", model, "--out", tmp_path / "a")
    assert code == 0, stderr
    (a,) = (tmp_path / "a" / "datasets" / "samples").rglob("*.parquet")
    (b,) = (tmp_path / "b" / "datasets" / "samples").rglob("*.parquet")
    assert a.relative_to(tmp_path / "a") == b.relative_to(tmp_path / "b")  # same ride, same name
    ta, tb = read_ride_table(a), read_ride_table(b)
    assert ta.signals.keys() == tb.signals.keys()
    for name in ta.signals:  # the same numbers, reconstructions included
        np.testing.assert_array_equal(ta.signals[name], tb.signals[name], err_msg=name)
    assert tb.meta["signals"]["axlebox_fl.acc.z"]["topic"] == "/sensors/box_fl"
    report = json.loads((tmp_path / "b" / "report.json").read_text())
    assert report["config"]["ingest"]["mapping"] == str(mapping.resolve())


def test_config_file_alone_then_flags_override_it(fleet: dict[str, Path], tmp_path: Path) -> None:
    one = sorted(fleet["rides"].glob("*.mcap"))[0]
    conf = tmp_path / "conf"
    conf.mkdir()
    (conf / "logs").mkdir()
    (conf / "logs" / one.name).write_bytes(one.read_bytes())
    (conf / "model.json").write_bytes(fleet["model"].read_bytes())
    (conf / "nightly.toml").write_text(
        'logs = ["logs"]\nmodel = "model.json"\nout = "out"\nworkers = 2\nsegment_m = 100\n'
        "[ingest]\nmax_gap_s = 0.1\nrequire = ['/vehicle/speed']\n"
        "[thresholds.D1]\nstd_m = 0.003\n"
    )
    code, stdout, stderr = _run("--config", conf / "nightly.toml")
    assert code == 0, stdout + stderr
    config = json.loads((conf / "out" / "report.json").read_text())["config"]
    assert config["config_file"] == str((conf / "nightly.toml").resolve())
    assert config["logs"] == [str(conf.resolve() / "logs")]
    assert config["model"] == str(conf.resolve() / "model.json")
    assert config["out"] == str(conf.resolve() / "out")
    assert (config["workers"], config["segment_m"], config["viz"]) == (2, 100.0, False)
    assert config["thresholds"]["D1"] == {"std_m": 0.003, "mean_to_peak_m": None}
    assert config["thresholds"]["D2"] == {"std_m": None, "mean_to_peak_m": 0.016}  # default
    assert config["ingest"]["max_gap_s"] == 0.1
    assert config["ingest"]["require"] == ["/vehicle/speed"]
    assert config["ingest"]["rate_hz"] == 150.0
    # flags override the file; a flag left at its default does not
    out = tmp_path / "elsewhere"
    code, stdout, stderr = _run(
        "--config", conf / "nightly.toml", "--out", out, "--workers", "1", "--max-gap", "0.2"
    )
    assert code == 0, stdout + stderr
    config = json.loads((out / "report.json").read_text())["config"]
    assert config["out"] == str(out.resolve()) and config["workers"] == 1
    assert config["segment_m"] == 100.0 and config["ingest"]["max_gap_s"] == 0.2
    assert config["ingest"]["require"] == ["/vehicle/speed"]


def test_config_file_errors_exit_2_in_one_line(fleet: dict[str, Path], tmp_path: Path) -> None:
    conf = tmp_path / "n.toml"
    conf.write_text(f'model = "{fleet["model"]}"\nworkerz = 3\n')
    code, stdout, stderr = _run("--config", conf)
    assert (code, stdout) == (2, "")
    assert stderr == (
        f"axlebox: error: {conf}: unknown key 'workerz', expected some of logs, model, out, "
        "workers, max_memory_gb, scheduler, viz, viz_connect, verify, segment_m, thresholds, "
        "ingest\n"
    )
    conf.write_text("[ingest]\nrate_hz = 'fast'\n")
    code, _, stderr = _run("--config", conf)
    assert code == 2
    assert stderr == f"axlebox: error: {conf}: [ingest]: rate_hz must be a number, got 'fast'\n"
    conf.write_text(f'model = "{fleet["model"]}"\n')
    code, _, stderr = _run(fleet["rides"], "--config", conf)
    assert code == 2 and f"Missing option '--out': give it here or as 'out' in {conf}" in stderr
    code, _, stderr = _run(
        fleet["rides"], "--model", fleet["model"], "--out", tmp_path / "o", "--map", conf
    )
    assert code == 2 and stderr.startswith(f"axlebox: error: {conf}: unknown tables")
    assert not (tmp_path / "o").exists()

"""``axlebox batch`` through click's runner: exit codes, messages, then the result."""

from __future__ import annotations

import json
from pathlib import Path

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

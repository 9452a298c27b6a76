from click.testing import CliRunner
from mcap.reader import make_reader

from axlebox.cli import cli


def test_simulate_writes_the_rides(tmp_path):
    result = CliRunner().invoke(
        cli,
        [
            "simulate",
            "--out",
            str(tmp_path / "rides"),
            "--rides",
            "2",
            "--duration",
            "2",
            "--seed",
            "4",
        ],
    )
    assert result.exit_code == 0, result.output
    files = sorted((tmp_path / "rides").glob("*.mcap"))
    assert [f.name for f in files] == ["fals-01-r000.mcap", "fals-01-r001.mcap"]
    with open(files[0], "rb") as f:
        stats = make_reader(f).get_summary().statistics
    assert stats.channel_count == 17
    assert 4700 < stats.message_count <= 16 * 300 + 20


def test_simulate_bad_track_class_is_one_line(tmp_path):
    result = CliRunner().invoke(cli, ["simulate", "--out", str(tmp_path), "--track-class", "fra9"])
    assert result.exit_code == 1
    assert result.output.strip().splitlines() == [
        "axlebox: error: unknown track class 'fra9'; expected one of fra1, fra2, fra3, fra4, "
        "fra5, fra6, ore-low, ore-high, smooth"
    ]
    assert not list(tmp_path.iterdir())


def test_simulate_missing_vehicle_file(tmp_path):
    missing = tmp_path / "nope.toml"
    result = CliRunner().invoke(
        cli, ["simulate", "--out", str(tmp_path / "o"), "--vehicle", str(missing)]
    )
    assert result.exit_code == 1
    assert result.output.strip() == f"axlebox: error: {missing}: vehicle file not found"


def test_bad_speed_range_is_a_usage_error(tmp_path):
    result = CliRunner().invoke(cli, ["simulate", "--out", str(tmp_path), "--speed-kmh", "100..30"])
    assert result.exit_code == 2
    assert "LOW must not exceed HIGH" in result.output


def test_a_vehicle_id_cannot_write_outside_out(tmp_path):
    out = tmp_path / "a" / "b" / "D"
    args = ["simulate", "--out", str(out), "--rides", "1", "--duration", "1"]
    result = CliRunner().invoke(cli, [*args, "--vehicle-id", "../../evil"])
    assert result.exit_code == 0, result.output
    everything = [p for p in tmp_path.rglob("*") if p.is_file()]
    assert len(everything) == 1 and everything[0].parent == out
    assert not everything[0].name.startswith((".", "_"))
    with open(everything[0], "rb") as f:  # the recorded ids are kept as given
        (md,) = [m for m in make_reader(f).iter_metadata() if m.name == "axlebox.ride"]
    assert md.metadata["vehicle"] == "../../evil"
    assert md.metadata["ride_id"] == "../../evil-r000"


def test_simulate_a_built_in_wagon_with_other_friction_and_sensor_errors(tmp_path):
    import json

    from axlebox.ingest import read_ride

    res = CliRunner().invoke(
        cli,
        [
            "simulate", "--out", str(tmp_path), "--rides", "1", "--duration", "3",
            "--vehicle", "y25", "--friction-coefficient", "0.1",
            "--acc-errors", "0.02", "0.01", "0.01", "--strain-gain-error", "0.02",
        ],
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    (path,) = tmp_path.glob("*.mcap")
    meta = read_ride(path).meta
    vehicle = json.loads(meta["vehicle_config"]["json"])
    assert vehicle["suspension"]["friction_coefficient"] == 0.1
    assert vehicle["suspension"]["second_stage_stiffness"] > 0  # the Y25 coil nest

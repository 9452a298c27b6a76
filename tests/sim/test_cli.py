import json

from click.testing import CliRunner
from mcap.reader import make_reader

from axlebox.cli import cli
from axlebox.sim import fleet_rides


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
    ids = [(r.spec.ride_id, r.spec.route_id) for r in fleet_rides(rides=2, duration_s=2, seed=4)]
    assert [f.name for f in files] == [f"{ride}.mcap" for ride, _ in ids]
    assert [f.name[:8] + f.name[-10:] for f in files] == [
        "fals-01--r000.mcap",
        "fals-01--r001.mcap",
    ]
    assert result.stdout == f"wrote 2 rides to {tmp_path / 'rides'} (route {ids[0][1]})\n"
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
    assert md.metadata["ride_id"].startswith("../../evil-")
    assert md.metadata["ride_id"].endswith("-r000")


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


def _ids(path):
    """(ride id, route id, strain form) of each simulated ride under ``path``."""
    out = []
    for f in sorted(path.glob("*.mcap")):
        with open(f, "rb") as fh:
            (md,) = [m for m in make_reader(fh).iter_metadata() if m.name == "axlebox.ride"]
        out.append((md.metadata["ride_id"], md.metadata["route_id"], md.metadata["strain_form"]))
    return out


def _simulate(out, *args):
    base = ["simulate", "--out", str(out), "--rides", "2", "--duration", "1", "--json"]
    result = CliRunner().invoke(cli, [*base, *args])
    assert result.exit_code == 0, result.output
    return result


def test_another_seed_gives_other_ride_and_route_ids(tmp_path):
    """seed 7 runs another line than seed 0: neither its rides nor its route share an id."""
    _simulate(tmp_path / "s0", "--seed", "0")
    _simulate(tmp_path / "s7", "--seed", "7")
    s0, s7 = _ids(tmp_path / "s0"), _ids(tmp_path / "s7")
    assert not {r for r, _, _ in s0} & {r for r, _, _ in s7}
    assert len({route for _, route, _ in s0}) == len({route for _, route, _ in s7}) == 1
    assert s0[0][1] != s7[0][1] and s0[0][1].startswith("line-")
    again = _simulate(tmp_path / "again", "--seed", "0")  # the same command, the same ids
    assert _ids(tmp_path / "again") == s0
    assert json.loads(again.stdout)["routes"] == [s0[0][1]]


def test_stretches_of_one_line_share_its_route_id_and_only_that(tmp_path):
    line = ["--seed", "3", "--route-length-m", "2000"]
    _simulate(tmp_path / "a", *line)
    _simulate(tmp_path / "b", *line, "--track-offset-m", "900")
    _simulate(tmp_path / "c", *line, "--track-seed", "4", "--track-offset-m", "900")
    a, b, c = (_ids(tmp_path / d) for d in "abc")
    assert a[0][1] == b[0][1] != c[0][1]  # same line; another line
    assert len({r for r, _, _ in a + b + c}) == 6  # six different rides, six ids


def test_a_given_route_id_and_the_bend_strain_form(tmp_path):
    from axlebox.ingest import read_ride

    _simulate(tmp_path / "bridge", "--route-id", "A12-north")
    _simulate(tmp_path / "bend", "--route-id", "A12-north", "--strain-form", "bend")
    bridge, bend = _ids(tmp_path / "bridge"), _ids(tmp_path / "bend")
    assert {(route, form) for _, route, form in bridge} == {("A12-north", "bridge")}
    assert {(route, form) for _, route, form in bend} == {("A12-north", "bend")}
    assert not {r for r, _, _ in bridge} & {r for r, _, _ in bend}  # other content, other ids
    table = read_ride(sorted((tmp_path / "bend").glob("*.mcap"))[0])
    assert {"ws1_left.bend.1", "ws1_left.bend.2", "ws1_right.bend.2"} <= set(table.signals)
    assert not any(".strain." in n for n in table.signals)


def test_an_empty_route_id_is_a_usage_error(tmp_path):
    result = CliRunner().invoke(cli, ["simulate", "--out", str(tmp_path), "--route-id", " "])
    assert result.exit_code == 2
    assert "Error: Invalid value for --route-id: must not be empty" in result.output
    assert not list(tmp_path.iterdir())

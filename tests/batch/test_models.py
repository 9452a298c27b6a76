"""One model per build or load state: each ride of a batch goes through the model whose
identification domain holds it (an empty and a loaded wagon, fitted each on its own rides), a
ride that fits none through the first, and the report says which model did each ride."""

from __future__ import annotations

from pathlib import Path

import pytest

from axlebox.batch import run_batch
from axlebox.process.fit import fit_targets
from axlebox.process.modelfile import load_model, save_model
from axlebox.process.pipeline import load_rides
from axlebox.sim import simulate_fleet
from axlebox.vehicle import builtin_vehicle
from tests.fast_fit import FAST

KW = {"duration_s": 6.0, "route_length_m": 3000.0, "speed_kmh": (40, 60)}


@pytest.fixture(scope="module")
def builds(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("builds")
    out: dict[str, Path] = {}
    for name, vehicle in (("empty", "y25"), ("loaded", "y25-loaded")):
        v = builtin_vehicle(vehicle)
        fit = list(simulate_fleet(base / f"fit-{name}", rides=2, seed=1, vehicle=v, **KW))
        save_model(fit_targets(load_rides(fit), ["ws1_left.force.z"], options=FAST), base / name)
        logs = base / "logs" / name
        list(simulate_fleet(logs, rides=1, seed=5, vehicle=v, track_offset_m=1500.0, **KW))
        out[name] = base / name
    out["logs"] = base / "logs"
    friction = builtin_vehicle("y25").updated({"suspension": {"friction_coefficient": 0.12}})
    list(simulate_fleet(base / "other" / "friction", rides=1, seed=6, vehicle=friction, **KW))
    out["other"] = base / "other"
    return out


def test_each_ride_goes_through_the_model_of_its_build(builds, tmp_path) -> None:
    empty, loaded = (load_model(builds[n]).sha256 for n in ("empty", "loaded"))
    report = run_batch(
        [builds["logs"], builds["other"]], [builds["empty"], builds["loaded"]], tmp_path / "out"
    )
    assert report.exit_code == 0, [r.error for r in report.failed]
    used = {Path(r.source).parent.name: (r.model_sha256, r.outside_domain) for r in report.ok}
    assert used["empty"] == (empty, ())
    assert used["loaded"] == (loaded, ())
    # of no build of the two: the first model, called outside
    assert used["friction"] == (empty, ("ws1_left.force.z",))
    assert report.model_sha256 == f"{empty}+{loaded}"
    assert report.model == f"{builds['empty'].resolve()}, {builds['loaded'].resolve()}"


def test_the_same_model_twice_is_refused(builds, tmp_path) -> None:
    from axlebox.batch import BatchError

    with pytest.raises(BatchError, match="several different ones"):
        run_batch([builds["logs"]], [builds["empty"], builds["empty"]], tmp_path / "out")


def test_reconstruct_files_chooses_the_same_way(builds, tmp_path) -> None:
    from axlebox.process.pipeline import reconstruct_files

    empty, loaded = (load_model(builds[n]).sha256 for n in ("empty", "loaded"))
    rides = sorted(builds["logs"].rglob("*.mcap"))
    done = reconstruct_files(rides, [builds["empty"], builds["loaded"]], tmp_path / "recon")
    assert {d.source.parent.name: d.model_sha256 for d in done} == {
        "empty": empty,
        "loaded": loaded,
    }

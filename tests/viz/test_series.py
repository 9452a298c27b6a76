"""Grouping signals into plots, the timelines and the validity lanes (pure functions)."""

import dataclasses
from types import MappingProxyType

import numpy as np
import pytest

from axlebox.errors import DataError
from axlebox.viz.series import (
    AXIS_COLORS,
    ROLE_COLORS,
    parse_signal,
    plan_plots,
    timelines,
    validity_changes,
)


@pytest.mark.parametrize(
    ("name", "role", "place", "group", "axis"),
    [
        ("ws1_left.force.z", "measured", "ws1_left", "force", "z"),
        ("recon.ws1_left.force.z", "reconstructed", "ws1_left", "force", "z"),
        ("truth.ws1_right.irr.y", "truth", "ws1_right", "irregularity", "y"),
        ("recon.ws1_left.irr.z", "reconstructed", "ws1_left", "irregularity", "z"),
        ("axlebox_fl.acc.z", "measured", "axlebox_fl", "acceleration", "z"),
        ("frame.gyro.x", "measured", "frame", "angular_rate", "x"),
        ("vehicle.speed", "measured", "vehicle", "speed", ""),
        ("truth.distance", "truth", "distance", "other", ""),
        ("imu.data.3", "measured", "imu", "data", "3"),
    ],
)
def test_parse_signal(name, role, place, group, axis):
    s = parse_signal(name)
    assert (s.role, s.place, s.group, s.axis) == (role, place, group, axis)


def test_forces_compare_roles_in_one_plot_with_named_distinct_colours(ride):
    plots = {p.entity: p for p in plan_plots(ride)}
    force = plots["/force/ws1_left/z"]
    assert force.signals == (
        "ws1_left.force.z",
        "recon.ws1_left.force.z",
        "truth.ws1_left.force.z",
    )
    assert force.names == (
        "measured ws1_left.force.z",
        "reconstructed ws1_left.force.z",
        "truth ws1_left.force.z",
    )
    assert force.colors == (
        ROLE_COLORS["measured"],
        ROLE_COLORS["reconstructed"],
        ROLE_COLORS["truth"],
    )
    assert len(set(force.colors)) == 3 and force.compares and force.unit == "N"
    acc = plots["/acceleration/axlebox_fl"]
    assert acc.signals == ("axlebox_fl.acc.x", "axlebox_fl.acc.y", "axlebox_fl.acc.z")
    assert acc.colors == (AXIS_COLORS["x"], AXIS_COLORS["y"], AXIS_COLORS["z"])
    assert not acc.compares
    assert set(plots) == {"/force/ws1_left/z", "/acceleration/axlebox_fl", "/speed/vehicle"}
    # every signal is shown exactly once
    shown = [s for p in plots.values() for s in p.signals]
    assert sorted(shown) == sorted(ride.signals)


def test_timelines_are_utc_nanoseconds_and_millimetres(ride):
    tl = timelines(ride)
    assert tl.timestamp.dtype == np.dtype("datetime64[ns]")
    assert np.array_equal(tl.timestamp.view(np.int64), ride.time)
    assert str(tl.timestamp[0]) == "2026-01-01T15:00:00.000000000"
    assert tl.distance_mm is not None
    assert np.array_equal(tl.distance_mm, np.rint(ride.distance * 1e3).astype(np.int64))


def test_distance_gaps_are_bridged_and_no_distance_means_no_timeline(ride):
    d = ride.distance.copy()
    d[10:20] = np.nan
    tl = timelines(dataclasses.replace(ride, distance=d))
    assert tl.distance_mm is not None
    assert np.array_equal(tl.distance_mm, np.rint(ride.distance * 1e3).astype(np.int64))
    none = timelines(dataclasses.replace(ride, distance=np.full(len(ride), np.nan)))
    assert none.distance_mm is None


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"time": np.zeros(0, np.int64)}, "no samples to record"),
        (
            {"time": np.zeros(5, np.float64)},
            "time must be int64 ns since the epoch, got dtype float64",
        ),
    ],
)
def test_bad_timelines(ride, change, match):
    with pytest.raises(DataError, match=match):
        timelines(dataclasses.replace(ride, **change))


def test_validity_changes():
    idx, state = validity_changes(np.array([False, True, True, False, True, True]))
    assert idx.tolist() == [0, 1, 3, 4]
    assert state.tolist() == [False, True, False, True]
    idx, state = validity_changes(np.ones(4, bool))
    assert idx.tolist() == [0] and state.tolist() == [True]


def test_plots_of_a_table_without_signals(ride):
    empty = dataclasses.replace(
        ride, signals=MappingProxyType({}), valid=MappingProxyType({}), units=MappingProxyType({})
    )
    assert plan_plots(empty) == ()


def test_nice_ticks_and_chart_frame():
    from axlebox.viz.charts import BOX, Curve, chart_frame, nice_ticks

    assert nice_ticks(-148.0, 3.0).tolist() == [
        -140.0,
        -120.0,
        -100.0,
        -80.0,
        -60.0,
        -40.0,
        -20.0,
        0.0,
    ]
    assert nice_ticks(0.0, 1.05).tolist() == [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]
    assert nice_ticks(1.0, 1.0).tolist() == [1.0]
    f = chart_frame(
        [Curve("a", np.array([0.0, 75.0]), np.array([-10.0, 10.0]), (1, 2, 3))],
        y_range=(-10.0, 10.0),
    )
    sx, sy = f.scale
    tx, ty = f.translation
    # data corners map onto the box, y upwards (Rerun's 2D y points down)
    assert f.x_range[0] * sx + tx == pytest.approx(0.0)
    assert 10.0 * -sy + ty == pytest.approx(0.0) and -10.0 * -sy + ty == pytest.approx(BOX[1])

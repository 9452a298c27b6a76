"""Time series of a ride grouped into plots: which signals share a plot, their names and colours.

Pure functions over a :class:`~axlebox.ingest.RideTable`; nothing here talks to Rerun.

Grouping
--------
A signal ``[recon.|truth.|truth_band.]<place>.<quantity>[.<axis>…]`` has a *role*:
``reconstructed`` (``recon.``), ``truth`` (``truth.``, the simulator's ground truth),
``truth_band`` (the truth band-passed to what the ride makes observable, see
:mod:`axlebox.viz.bands`), ``band_low``/``band_high`` (``recon_low.``/``recon_high.``: the
reconstruction ∓ 1.96 σ of its ``recon.<signal>.std``) or ``measured``.

* forces and irregularities: one plot per place and axis, the roles side by side
  (``/force/ws1_left/z`` = measured, reconstructed, truth), coloured by role;
* everything else: one plot per quantity and place, the axes side by side
  (``/acceleration/axlebox_fl`` = x, y, z), coloured by axis.

Each plot is one Rerun entity whose rows hold one scalar per series (the series order is
:attr:`Plot.signals`), so a ride of ``n`` samples logs ``n`` rows per plot.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from axlebox.errors import DataError
from axlebox.ingest import RideTable

__all__ = [
    "AXIS_COLORS",
    "ROLE_COLORS",
    "ROLE_LABELS",
    "Plot",
    "SignalName",
    "Timelines",
    "parse_signal",
    "plan_plots",
    "timelines",
    "validity_changes",
]

#: Named role colours (Tableau 10): measured blue, reconstructed orange, truth green, truth in
#: the observable band light green.
ROLE_COLORS: dict[str, tuple[int, int, int]] = {
    "measured": (31, 119, 180),
    "reconstructed": (255, 127, 14),
    "truth": (44, 160, 44),
    "truth_band": (152, 223, 138),
    "band_low": (255, 187, 120),
    "band_high": (255, 187, 120),
}
#: How a role reads in a legend.
ROLE_LABELS = {
    "measured": "measured",
    "reconstructed": "reconstructed",
    "truth": "truth",
    "truth_band": "truth in the observable band",
    "band_low": "reconstructed − 1.96σ",
    "band_high": "reconstructed + 1.96σ",
}

#: Axis colours for plots that show the axes of one place: x red, y green, z blue.
AXIS_COLORS: dict[str, tuple[int, int, int]] = {
    "x": (214, 39, 40),
    "y": (44, 160, 44),
    "z": (31, 119, 180),
}
_OTHER_COLORS = ((148, 103, 189), (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34))

_PREFIX_ROLE = {
    "recon": "reconstructed",
    "truth": "truth",
    "truth_band": "truth_band",
    "recon_low": "band_low",
    "recon_high": "band_high",
}
_ROLE_ORDER = {
    "measured": 0,
    "reconstructed": 1,
    "band_low": 2,
    "band_high": 3,
    "truth": 4,
    "truth_band": 5,
}

#: Quantity (second name part) → entity-path group; unknown quantities keep their own name.
QUANTITY_GROUPS: dict[str, str] = {
    "force": "force",
    "irr": "irregularity",
    "acc": "acceleration",
    "gyro": "angular_rate",
    "speed": "speed",
    "strain": "strain",
}
#: Groups whose plots compare roles (one plot per place and axis).
ROLE_GROUPS = frozenset({"force", "irregularity"})


@dataclass(frozen=True)
class SignalName:
    """The parts of a signal name (``<place>.<quantity>.<axis>``)."""

    signal: str
    role: str
    place: str
    group: str
    axis: str

    @property
    def base(self) -> str:
        """The name without its ``recon.``/``truth.`` prefix."""
        return self.signal.split(".", 1)[1] if self.role != "measured" else self.signal


def _part(text: str) -> str:
    # entity-path parts: letters, digits, "_" and "-" only (dots would need escaping)
    return "".join(c if c.isalnum() or c in "_-" else "_" for c in text) or "_"


def parse_signal(name: str) -> SignalName:
    """Role, place, entity group and axis of a signal name.

    Examples
    --------
    >>> s = parse_signal("recon.ws1_left.force.z")
    >>> s.role, s.place, s.group, s.axis
    ('reconstructed', 'ws1_left', 'force', 'z')
    >>> parse_signal("vehicle.speed").axis
    ''
    """
    parts = name.split(".")
    role = "measured"
    if len(parts) > 1 and parts[0] in _PREFIX_ROLE:
        role = _PREFIX_ROLE[parts[0]]
        parts = parts[1:]
    place = _part(parts[0])
    quantity = parts[1] if len(parts) > 1 else "other"
    group = QUANTITY_GROUPS.get(quantity, _part(quantity))
    axis = "_".join(_part(p) for p in parts[2:])
    return SignalName(signal=name, role=role, place=place, group=group, axis=axis)


@dataclass(frozen=True)
class Plot:
    """One plot: an entity path and the signals it shows, in series order.

    Attributes
    ----------
    entity : str
        Rerun entity path, e.g. ``/force/ws1_left/z``.
    group : str
        ``force``, ``irregularity``, ``acceleration``, ``speed`` …
    title : str
        View title, e.g. ``"force ws1_left z"``.
    signals : tuple of str
        Ride-table columns, one series each.
    names : tuple of str
        Series names shown in the legend (``"measured ws1_left.force.z"``).
    colors : tuple of (r, g, b)
        Series colours.
    unit : str
        The signals' unit (of the first signal; the signals of one plot share it).
    """

    entity: str
    group: str
    title: str
    signals: tuple[str, ...]
    names: tuple[str, ...]
    colors: tuple[tuple[int, int, int], ...]
    unit: str

    @property
    def roles(self) -> tuple[str, ...]:
        """Role of each series."""
        return tuple(parse_signal(s).role for s in self.signals)

    @property
    def compares(self) -> bool:
        """Whether the plot holds a reconstruction next to a reference (measured or truth)."""
        roles = set(self.roles)
        return "reconstructed" in roles and len(roles) > 1


def _plot_key(s: SignalName) -> tuple[str, ...]:
    if s.group in ROLE_GROUPS:
        return (s.group, s.place, s.axis)
    return (s.group, s.place)


def plan_plots(table: RideTable) -> tuple[Plot, ...]:
    """Group a ride's signals into plots (module docstring), in a stable order.

    Parameters
    ----------
    table : RideTable

    Returns
    -------
    tuple of Plot
        Sorted by entity path; the series of a plot by role (measured, reconstructed, truth)
        or by axis.
    """
    members: dict[tuple[str, ...], list[SignalName]] = {}
    for name in table.signals:
        s = parse_signal(name)
        members.setdefault(_plot_key(s), []).append(s)
    plots = []
    for key in sorted(members):
        sigs = members[key]
        by_role = key[0] in ROLE_GROUPS
        sigs.sort(key=lambda s: (_ROLE_ORDER[s.role], s.axis, s.signal))
        entity = "/" + "/".join(p for p in key if p)
        colors = []
        for i, s in enumerate(sigs):
            if by_role:
                colors.append(ROLE_COLORS[s.role])
            else:
                colors.append(AXIS_COLORS.get(s.axis, _OTHER_COLORS[i % len(_OTHER_COLORS)]))
        names = tuple(f"{ROLE_LABELS[s.role]} {s.base}" for s in sigs)
        plots.append(
            Plot(
                entity=entity,
                group=key[0],
                title=" ".join(p for p in key if p),
                signals=tuple(s.signal for s in sigs),
                names=names,
                colors=tuple(colors),
                unit=table.units.get(sigs[0].signal, ""),
            )
        )
    return tuple(plots)


@dataclass(frozen=True)
class Timelines:
    """The two timelines of a ride.

    Attributes
    ----------
    timestamp : ndarray of datetime64[ns], shape (n,)
        UTC sample times (Rerun ``timestamp`` timeline).
    distance_mm : ndarray of int64, shape (n,) or None
        Distance along the track in mm (Rerun sequence timeline ``distance_mm``), gaps
        bridged linearly; ``None`` when the ride has no distance (no speed signal).
    """

    timestamp: NDArray[np.datetime64]
    distance_mm: NDArray[np.int64] | None


def timelines(table: RideTable) -> Timelines:
    """The UTC timestamp and distance timelines of a ride.

    Rerun reads plain numbers on a timestamp timeline as *seconds*; the int64 nanoseconds of
    the ride table are therefore passed as ``datetime64[ns]`` (same bits, no copy). Distance
    in m becomes integer millimetres (sequence timelines are integers).

    Raises
    ------
    DataError
        If the table has no rows or its time is not int64 nanoseconds.
    """
    time = np.asarray(table.time)
    if time.ndim != 1 or time.size == 0:
        raise DataError(f"ride {table.ride_id or '?'}: no samples to record")
    if time.dtype != np.int64:
        raise DataError(
            f"ride {table.ride_id or '?'}: time must be int64 ns since the epoch, "
            f"got dtype {time.dtype}"
        )
    stamp = time.view("datetime64[ns]")
    dist = np.asarray(table.distance, dtype=np.float64)
    ok = np.isfinite(dist)
    if dist.shape != time.shape or not ok.any():
        return Timelines(stamp, None)
    if not ok.all():
        idx = np.arange(dist.size)
        dist = np.interp(idx, idx[ok], dist[ok])
    return Timelines(stamp, np.rint(dist * 1e3).astype(np.int64))


def validity_changes(valid: NDArray[np.bool_]) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """Sample indices where a validity mask changes, and the state from there on.

    Examples
    --------
    >>> idx, state = validity_changes(np.array([True, True, False, False, True]))
    >>> idx.tolist(), state.tolist()
    ([0, 2, 4], [True, False, True])
    """
    v = np.asarray(valid, dtype=bool)
    if v.size == 0:
        return np.zeros(0, np.int64), np.zeros(0, bool)
    idx = np.concatenate([[0], np.flatnonzero(v[1:] != v[:-1]) + 1]).astype(np.int64)
    return idx, v[idx]

"""The viewer layout of a ride recording, built from the plans alone (no data).

Tabs: *Forces* (measured vs reconstructed vs truth per side and direction, and the speed),
*Irregularities*, *Accelerations*, *Spectra* (PSD linear and dB, coherence), *Model*
(diagnostics, when a model is given) and *Ride* (summary, validity lanes, every other
signal). The time panel opens on the UTC ``timestamp`` timeline; ``distance_mm`` is the
other one.
"""

from __future__ import annotations

from collections.abc import Sequence

import rerun.blueprint as rrb

from axlebox.errors import InputError
from axlebox.viz.diagnostics import TargetDiagnostics
from axlebox.viz.series import Plot
from axlebox.viz.spectra import SpectrumComparison

__all__ = ["DISTANCE", "TIMESTAMP", "build_blueprint"]

#: Timeline names.
TIMESTAMP = "timestamp"
DISTANCE = "distance_mm"

_MAIN = {"force": "Forces", "irregularity": "Irregularities"}
_MOTION = ("acceleration", "angular_rate")


def _series_view(plot: Plot) -> rrb.TimeSeriesView:
    unit = f" [{plot.unit}]" if plot.unit else ""
    return rrb.TimeSeriesView(origin=plot.entity, name=f"{plot.title}{unit}")


def _grid(name: str, views: Sequence[rrb.View | rrb.Container], columns: int = 2) -> rrb.Grid:
    return rrb.Grid(*views, grid_columns=columns, name=name)


def _spectra_tab(comparisons: Sequence[SpectrumComparison]) -> rrb.Container:
    rows = [
        rrb.Horizontal(
            rrb.Spatial2DView(origin=f"{c.entity}/psd", name=f"{c.title}: PSD [1/Hz]"),
            rrb.Spatial2DView(origin=f"{c.entity}/psd_db", name=f"{c.title}: PSD [dB]"),
            rrb.Spatial2DView(origin=f"{c.entity}/coherence", name=f"{c.title}: coherence"),
            name=c.title,
        )
        for c in comparisons
    ]
    # one comparison per tab: three charts side by side stay readable
    return rrb.Tabs(*rows, name="Spectra")


def _target_views(d: TargetDiagnostics) -> rrb.Container:
    views: list[rrb.View] = []
    if d.bode is not None:
        views.append(
            rrb.Spatial2DView(origin=f"{d.entity}/bode/magnitude_db", name="Bode |H| [dB]")
        )
        views.append(rrb.Spatial2DView(origin=f"{d.entity}/bode/phase_deg", name="Bode ∠H [°]"))
    if d.pole_zero is not None:
        views.append(rrb.Spatial2DView(origin=f"{d.entity}/pole_zero", name="poles × zeros ○"))
    if d.residuals is not None:
        views.append(
            rrb.BarChartView(origin=f"{d.entity}/residuals", name="residual autocorrelation")
        )
    if d.stability is not None:
        views.append(
            rrb.Spatial2DView(origin=f"{d.entity}/stability", name="pole stability (Hz × order)")
        )
    views.append(rrb.TextDocumentView(origin=f"{d.entity}/summary", name="model"))
    return rrb.Grid(*views, grid_columns=3, name=d.name)


def build_blueprint(
    plots: Sequence[Plot],
    spectra: Sequence[SpectrumComparison] = (),
    diagnostics: Sequence[TargetDiagnostics] = (),
    *,
    active_tab: str | None = None,
) -> rrb.Blueprint:
    """The blueprint of a ride recording (module docstring).

    Parameters
    ----------
    plots : sequence of Plot
        From :func:`axlebox.viz.series.plan_plots`.
    spectra : sequence of SpectrumComparison
    diagnostics : sequence of TargetDiagnostics
        Empty without a model.
    active_tab : str, optional
        The tab the viewer opens on (``"Forces"``, ``"Spectra"``, ``"Model"`` …; default
        the first).
    """
    tabs: list[rrb.Container] = []
    speed = [_series_view(p) for p in plots if p.group == "speed"]
    shown: set[str] = set()
    for group, name in _MAIN.items():
        # the plots that a reader compares: those with a reconstruction or a measurement
        main = [p for p in plots if p.group == group and set(p.roles) - {"truth"}]
        if not main:
            continue
        shown.update(p.entity for p in main)
        views: list[rrb.View | rrb.Container] = [_grid(name, [_series_view(p) for p in main])]
        if group == "force" and speed:
            views.extend(speed)
            shown.update(p.entity for p in plots if p.group == "speed")
        shares = [3.0, *([1.0] * (len(views) - 1))] if len(views) > 1 else None
        tabs.append(rrb.Vertical(*views, name=name, row_shares=shares))
    motion = [p for p in plots if p.group in _MOTION]
    if motion:
        shown.update(p.entity for p in motion)
        tabs.append(_grid("Accelerations", [_series_view(p) for p in motion]))
    if spectra:
        tabs.append(_spectra_tab(spectra))
    if diagnostics:
        model_tabs = [_target_views(d) for d in diagnostics]
        tabs.append(
            rrb.Tabs(
                *model_tabs,
                rrb.TextDocumentView(origin="/model/summary", name="Model file"),
                name="Model",
            )
        )
    rest = [_series_view(p) for p in plots if p.entity not in shown]
    ride: list[rrb.View | rrb.Container] = [
        rrb.Horizontal(
            rrb.TextDocumentView(origin="/ride/summary", name="Ride"),
            rrb.StateTimelineView(origin="/validity", name="Validity (gaps in red)"),
            column_shares=[1, 2],
        )
    ]
    if rest:
        ride.append(_grid("Other signals", rest, columns=3))
    tabs.append(rrb.Vertical(*ride, name="Ride", row_shares=[2, 3] if rest else None))
    names = [str(t.name) for t in tabs]
    if active_tab is not None and active_tab not in names:
        raise InputError(f"active_tab must be one of {names}, got {active_tab!r}")
    # rerun matches a tab by name only for views: give containers by index
    active = names.index(active_tab) if active_tab is not None else None
    return rrb.Blueprint(
        rrb.Tabs(*tabs, active_tab=active),
        rrb.TimePanel(timeline=TIMESTAMP),
        rrb.SelectionPanel(state=rrb.PanelState.Collapsed),
        collapse_panels=False,
    )

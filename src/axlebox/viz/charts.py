"""x–y charts in a Rerun 2D view: curves over frequency, lag or order, with axes and ticks.

Rerun plots lines only against its (one, global) timeline; spectra, Bode plots and the
stability diagram have another abscissa. They are drawn as line strips / points in a
``Spatial2DView`` instead: the data keep their own units (Hz, dB, order) and a
``Transform3D`` on the chart's ``data`` entity maps them into a fixed box, y upwards. Axes,
grid lines, tick labels and a legend are drawn in the same data coordinates. Line widths and
point sizes are given in UI points (negative radii) so the non-uniform scale does not
distort them.

:func:`chart_frame` and :func:`nice_ticks` are pure; :func:`log_chart` logs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import rerun as rr
from numpy.typing import NDArray

__all__ = ["BOX", "ChartFrame", "Curve", "chart_frame", "log_chart", "nice_ticks"]

FloatArray = NDArray[np.float64]

#: Width and height of the chart box in scene units.
BOX = (400.0, 250.0)
_AXIS = (150, 150, 150)
_GRID = (70, 70, 70)


@dataclass(frozen=True)
class Curve:
    """One series of a chart: a line (or points), its entity name, legend label and colour."""

    name: str
    x: FloatArray
    y: FloatArray
    color: tuple[int, ...]
    points: bool = False
    label: str = ""

    @property
    def legend(self) -> str:
        return self.label or self.name


@dataclass(frozen=True)
class ChartFrame:
    """Data ranges, ticks, and the transform from data to box coordinates.

    Box coordinates: ``X = (x − x0)·sx``, ``Y = (y1 − y)·sy`` (Rerun's 2D y points down), i.e.
    ``translation = (−x0·sx, y1·sy)``, ``scale = (sx, −sy)``.
    """

    x_range: tuple[float, float]
    y_range: tuple[float, float]
    x_ticks: FloatArray
    y_ticks: FloatArray

    @property
    def scale(self) -> tuple[float, float]:
        return (
            BOX[0] / (self.x_range[1] - self.x_range[0]),
            BOX[1] / (self.y_range[1] - self.y_range[0]),
        )

    @property
    def translation(self) -> tuple[float, float]:
        sx, sy = self.scale
        return (-self.x_range[0] * sx, self.y_range[1] * sy)


def nice_ticks(lo: float, hi: float, *, target: int = 5) -> FloatArray:
    """Round tick values (1, 2, 5 × 10ᵏ steps) inside ``[lo, hi]``.

    Examples
    --------
    >>> nice_ticks(0.0, 75.0).tolist()
    [0.0, 20.0, 40.0, 60.0]
    """
    span = hi - lo
    if not (math.isfinite(span) and span > 0):
        return np.asarray([lo], dtype=np.float64)
    raw = span / max(target, 1)
    mag = 10.0 ** math.floor(math.log10(raw))
    # the 1-2-5 step whose tick count is closest to the target (in ratio)
    step = min(
        (m * mag for m in (1.0, 2.0, 5.0, 10.0)), key=lambda st: abs(math.log(span / st / target))
    )
    first = math.ceil(lo / step) * step
    ticks = np.arange(first, hi + step * 1e-9, step)
    return np.round(ticks, max(0, -math.floor(math.log10(step))))


def _range(values: Sequence[FloatArray], fixed: tuple[float, float] | None) -> tuple[float, float]:
    if fixed is not None:
        return fixed
    finite = [v[np.isfinite(v)] for v in values]
    finite = [v for v in finite if v.size]
    if not finite:
        return (0.0, 1.0)
    lo = float(min(v.min() for v in finite))
    hi = float(max(v.max() for v in finite))
    if hi - lo <= 1e-12 * max(1.0, abs(hi)):
        pad = max(abs(hi) * 0.1, 1.0)
        return (lo - pad, hi + pad)
    pad = 0.04 * (hi - lo)
    return (lo - pad, hi + pad)


def chart_frame(
    curves: Sequence[Curve],
    *,
    x_range: tuple[float, float] | None = None,
    y_range: tuple[float, float] | None = None,
) -> ChartFrame:
    """Ranges (the data's, padded, unless given) and ticks of a chart."""
    xr = _range([c.x for c in curves], x_range)
    yr = _range([c.y for c in curves], y_range)
    return ChartFrame(xr, yr, nice_ticks(*xr), nice_ticks(*yr))


def _fmt(v: float) -> str:
    return f"{v:g}" if abs(v) >= 1e-3 or v == 0 else f"{v:.1e}"


def log_chart(
    rec: rr.RecordingStream,
    root: str,
    curves: Sequence[Curve],
    *,
    x_label: str,
    y_label: str,
    x_range: tuple[float, float] | None = None,
    y_range: tuple[float, float] | None = None,
) -> ChartFrame:
    """Log a chart under ``root``: ``root/data`` (transform), one entity per curve below it
    (``root/data/<curve name>``, in data units), and ``root/data/{frame,grid,ticks,legend}``.
    """
    frame = chart_frame(curves, x_range=x_range, y_range=y_range)
    (x0, x1), (y0, y1) = frame.x_range, frame.y_range
    tx, ty = frame.translation
    sx, sy = frame.scale
    data = f"{root}/data"
    rec.log(data, rr.Transform3D(translation=[tx, ty, 0.0], scale=[sx, -sy, 1.0]), static=True)
    box = [[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]]
    rec.log(f"{data}/frame", rr.LineStrips2D([box], radii=-0.75, colors=[_AXIS]), static=True)
    grid = [[[x, y0], [x, y1]] for x in frame.x_ticks] + [[[x0, y], [x1, y]] for y in frame.y_ticks]
    rec.log(f"{data}/grid", rr.LineStrips2D(grid, radii=-0.4, colors=[_GRID]), static=True)
    dy, dx = 0.05 * (y1 - y0), 0.02 * (x1 - x0)
    pos = [[x, y0 - dy] for x in frame.x_ticks] + [[x0 - dx, y] for y in frame.y_ticks]
    labels = [_fmt(float(x)) for x in frame.x_ticks] + [_fmt(float(y)) for y in frame.y_ticks]
    pos += [[0.5 * (x0 + x1), y0 - 2.6 * dy], [x0 - 4 * dx, y1 + 1.2 * dy]]
    labels += [x_label, y_label]
    rec.log(
        f"{data}/ticks",
        rr.Points2D(pos, radii=-0.5, colors=[_AXIS], labels=labels, show_labels=True),
        static=True,
    )
    legend_pos = [[x1 - 0.3 * (x1 - x0), y1 - (i + 1) * 2.2 * dy] for i in range(len(curves))]
    rec.log(
        f"{data}/legend",
        rr.Points2D(
            legend_pos,
            radii=-4.0,
            colors=[c.color for c in curves],
            labels=[c.legend for c in curves],
            show_labels=True,
        ),
        static=True,
    )
    for c in curves:
        xy = np.column_stack([c.x, c.y]).astype(np.float64)
        path = f"{data}/{c.name}"
        if c.points:
            rec.log(path, rr.Points2D(xy, radii=-2.5, colors=[c.color]), static=True)
        else:
            rec.log(
                path,
                rr.LineStrips2D(
                    [xy], radii=-1.0, colors=[c.color], labels=[c.legend], show_labels=False
                ),
                static=True,
            )
    return frame

"""The ``axlebox`` command line: parse, call the library, print. Nothing else lives here.

Library errors (:class:`axlebox.errors.AxleboxError`) become one line on stderr and exit code 1
(2 for usage errors, from click); ``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import functools
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import click

from axlebox import __version__
from axlebox.errors import AxleboxError

F = TypeVar("F", bound=Callable[..., Any])


def _library_errors(func: F) -> F:
    """Turn library errors into one line on stderr and a non-zero exit."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except AxleboxError as err:
            if click.get_current_context().find_root().params.get("debug"):
                raise
            click.echo(f"axlebox: error: {err}", err=True)
            sys.exit(1)

    return wrapper  # type: ignore[return-value]


def _parse_range(text: str, *, name: str) -> tuple[float, float]:
    """Parse ``"30..100"`` (or a single number) into a (low, high) pair."""
    lo, sep, hi = text.partition("..")
    try:
        low = float(lo)
        high = float(hi) if sep else low
    except ValueError:
        raise click.BadParameter(f"expected a number or LOW..HIGH, got {text!r}", param_hint=name)
    if high < low:
        raise click.BadParameter(f"LOW must not exceed HIGH, got {text!r}", param_hint=name)
    return low, high


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="axlebox")
@click.option("--debug", is_flag=True, help="Show tracebacks instead of one-line errors.")
def cli(debug: bool) -> None:
    """Wheel-rail contact forces and rail irregularities from axle-box accelerations."""


@cli.command()
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), required=True,
              help="Directory for the MCAP ride logs (created if missing).")
@click.option("--rides", type=click.IntRange(min=1), default=8, show_default=True)
@click.option("--seed", type=int, default=0, show_default=True, help="Same seed, same bytes.")
@click.option("--duration", type=click.FloatRange(min=1.0), default=20.0, show_default=True,
              help="Seconds per ride.")
@click.option("--speed-kmh", default="30..100", show_default=True,
              help="Speed, or LOW..HIGH spread over the rides.")
@click.option("--speed-variation", type=click.FloatRange(0.0, 0.5), default=0.0,
              show_default=True, help="Relative speed variation within a ride (0 = constant).")
@click.option("--encoding", type=click.Choice(["ros2", "protobuf", "json"]), default="ros2",
              show_default=True)
@click.option("--vehicle", "vehicle_file", type=click.Path(dir_okay=False, path_type=Path),
              help="Vehicle TOML (default: the built-in empty Fals wagon).")
@click.option("--track-class", default="fra4", show_default=True,
              help="Track quality: fra1..fra6, ore-low, ore-high.")
@click.option("--drop-rate", type=click.FloatRange(0.0, 0.5), default=0.001, show_default=True,
              help="Fraction of sensor messages lost.")
@click.option("--jitter-ms", type=click.FloatRange(min=0.0), default=0.2, show_default=True,
              help="Standard deviation of the header-stamp jitter.")
@click.option("--vehicle-id", default="fals-01", show_default=True)
@click.option("--json", "as_json", is_flag=True, help="Print a machine-readable summary.")
@_library_errors
def simulate(out_dir: Path, rides: int, seed: int, duration: float, speed_kmh: str,
             speed_variation: float, encoding: str, vehicle_file: Path | None, track_class: str,
             drop_rate: float, jitter_ms: float, vehicle_id: str, as_json: bool) -> None:
    """Simulate rides of the vehicle-track model and write them as MCAP logs with ground truth."""
    from axlebox.sim import SensorOptions, load_vehicle, simulate_fleet

    vehicle = load_vehicle(vehicle_file)
    low, high = _parse_range(speed_kmh, name="--speed-kmh")
    sensors = SensorOptions(drop_rate=drop_rate, jitter_s=jitter_ms * 1e-3)
    written = []
    with _progress(rides, "simulating") as advance:
        for path in simulate_fleet(
            out_dir, vehicle=vehicle, rides=rides, seed=seed, duration_s=duration,
            speed_kmh=(low, high), speed_variation=speed_variation, encoding=encoding,
            track_class=track_class, sensors=sensors, vehicle_id=vehicle_id,
        ):
            written.append(path)
            advance(path.name)
    if as_json:
        click.echo(json.dumps({"rides": [str(p) for p in written]}, indent=2))
    else:
        click.echo(f"wrote {len(written)} rides to {out_dir}")


@cli.command()
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path),
              default=Path("demo-output"), show_default=True)
@click.option("--seed", type=int, default=0, show_default=True)
@_library_errors
def demo(out_dir: Path, seed: int) -> None:
    """Run the pipeline on a built-in simulated fleet (8 rides like the paper's experiment)."""
    ctx = click.get_current_context()
    ctx.invoke(simulate, out_dir=out_dir / "rides", rides=8, seed=seed, duration=20.0,
               speed_kmh="30..100", speed_variation=0.0, encoding="ros2", vehicle_file=None,
               track_class="fra4", drop_rate=0.001, jitter_ms=0.2, vehicle_id="fals-01",
               as_json=False)


class _progress:
    """A rich progress bar on a terminal, plain lines otherwise."""

    def __init__(self, total: int, label: str) -> None:
        self.total = total
        self.label = label
        self.done = 0
        self._bar: Any = None

    def __enter__(self) -> Callable[[str], None]:
        if sys.stderr.isatty():
            from rich.progress import Progress

            self._bar = Progress(transient=True)
            self._bar.start()
            self._task = self._bar.add_task(self.label, total=self.total)
        return self.advance

    def advance(self, item: str) -> None:
        self.done += 1
        if self._bar is not None:
            self._bar.update(self._task, advance=1, description=f"{self.label} {item}")
        else:
            click.echo(f"{self.label} {self.done}/{self.total} {item}", err=True)

    def __exit__(self, *exc: object) -> None:
        if self._bar is not None:
            self._bar.stop()


def main() -> None:
    """Console-script entry point."""
    cli(prog_name="axlebox")


if __name__ == "__main__":
    main()

"""The ``axlebox`` command line: parse, call the library, print. Nothing else lives here.

No verb writes over one of its inputs: each checks its outputs against everything it reads
(:func:`axlebox.paths.check_not_inputs`) before any work; ``export`` and ``batch``, whose
output names come from the data, do it in the library, as ``reconstruct`` does
(:func:`axlebox.process.pipeline.reconstruct_files`).

Library errors (:class:`axlebox.errors.AxleboxError`) become one line on stderr and exit code 1
(2 for usage errors, from click); ``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import json
import math
import sys
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from axlebox import __version__
from axlebox.errors import AxleboxError, AxleboxWarning
from axlebox.paths import check_not_inputs

if TYPE_CHECKING:
    from axlebox.vehicle import Vehicle

#: ``fit`` choices: the method registry's names and defaults (axlebox.process.methods), the
#: SISO structures and the inverse stabilisations; written out so that ``axlebox --help`` does
#: not import the numerics (tests/test_cli_errors.py checks them against the library)
FIT_METHODS = ("miso", "fir", "narx", "siso")
DEFAULT_FIT_METHODS = ("miso", "fir", "narx")
SISO_STRUCTURES = ("arx", "oe", "armax", "bj", "ararx")
INVERT_METHODS = ("direct", "noncausal", "preview", "reflect", "zpetc")


def _internal_error_line(err: BaseException) -> str:
    text = " ".join(str(err).split()) or repr(err)
    return (
        f"axlebox: internal error: {type(err).__name__}: {text[:500]} "
        "(rerun with --debug for the traceback)"
    )


class _Verbs(click.Group):
    """The command group; every verb's errors end here as one line on stderr, exit code 1.

    Library errors (:class:`AxleboxError`) and ``OSError`` (a disk, a permission or a path
    the library did not foresee) print ``axlebox: error: …``; any other exception is a bug or
    a library change and prints ``axlebox: internal error: <Type>: …``. ``--debug`` raises
    instead. Click's own exceptions (usage errors, exit, abort) keep their meaning.
    """

    def invoke(self, ctx: click.Context) -> Any:
        try:
            return super().invoke(ctx)
        except (click.ClickException, click.exceptions.Exit, click.Abort):
            raise
        except (AxleboxError, OSError) as err:
            if ctx.params.get("debug"):
                raise
            click.echo(f"axlebox: error: {err}", err=True)
            sys.exit(1)
        except Exception as err:
            if ctx.params.get("debug"):
                raise
            click.echo(_internal_error_line(err), err=True)
            sys.exit(1)


class _Number(click.FloatRange):
    """A finite number inside ``[low, high]`` (NaN and infinities refused; bounds in --help)."""

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None) -> Any:
        number = super().convert(value, param, ctx)
        if not math.isfinite(number):
            self.fail(f"{value!r} is not a finite number.", param, ctx)
        return number


def _parse_range(text: str, *, name: str, bounds: tuple[float, float]) -> tuple[float, float]:
    """Parse ``"30..100"`` (or a single number) into a (low, high) pair inside ``bounds``."""
    lo, sep, hi = text.partition("..")
    try:
        low = float(lo)
        high = float(hi) if sep else low
    except ValueError:
        raise click.BadParameter(
            f"expected a number or LOW..HIGH, got {text!r}", param_hint=name
        ) from None
    if high < low:
        raise click.BadParameter(f"LOW must not exceed HIGH, got {text!r}", param_hint=name)
    if not (bounds[0] <= low and high <= bounds[1]):  # also refuses NaN
        raise click.BadParameter(
            f"expected values from {bounds[0]:g} to {bounds[1]:g}, got {text!r}", param_hint=name
        )
    return low, high


@click.group(cls=_Verbs, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="axlebox")
@click.option("--debug", is_flag=True, help="Show tracebacks instead of one-line errors.")
def cli(debug: bool) -> None:
    """Wheel-rail contact forces and rail irregularities from axle-box accelerations."""


@cli.command()
@click.option(
    "--out",
    "out_dir",
    type=click.Path(file_okay=False, path_type=Path),
    required=True,
    help="Directory for the MCAP ride logs (created if missing).",
)
@click.option("--rides", type=click.IntRange(1, 10_000), default=8, show_default=True)
@click.option(
    "--seed",
    type=click.IntRange(min=0),
    default=0,
    show_default=True,
    help="Same seed, same bytes.",
)
@click.option(
    "--duration",
    type=_Number(1.0, 86_400.0),
    default=20.0,
    show_default=True,
    help="Seconds per ride (1 to 86 400).",
)
@click.option(
    "--speed-kmh",
    default="30..100",
    show_default=True,
    help="Speed, or LOW..HIGH spread over the rides (1 to 200 km/h).",
)
@click.option(
    "--speed-variation",
    type=_Number(0.0, 0.5),
    default=0.0,
    show_default=True,
    help="Relative speed variation within a ride (0 = constant).",
)
@click.option(
    "--encoding", type=click.Choice(["ros2", "protobuf", "json"]), default="ros2", show_default=True
)
@click.option(
    "--vehicle",
    "vehicle_file",
    metavar="FILE|NAME",
    help="Vehicle TOML, or a built-in wagon: fals (default: the empty Fals, linear "
    "suspension), y25 (Lenoir friction dampers, two-stage springs), y25-loaded.",
)
@click.option(
    "--friction-coefficient",
    type=_Number(0.0, 0.5),
    help="Lenoir damper friction coefficient μ (0 to 0.5; default: the vehicle's).",
)
@click.option("--track-seed", type=click.IntRange(min=0), help="Another line (default: --seed).")
@click.option(
    "--track-offset-m",
    type=_Number(0.0, 1e6),
    default=0.0,
    show_default=True,
    help="Start this far along the line (another stretch; 0 to 1e6 m).",
)
@click.option(
    "--route-length-m",
    type=_Number(1.0, 1e6),
    help="Length of the line (fix it to compare stretches of one line; 1 to 1e6 m).",
)
@click.option(
    "--acc-errors",
    nargs=3,
    type=_Number(0.0, 0.2),
    metavar="SCALE CROSS MISALIGN",
    help="Accelerometer installation errors (std): scale, cross-axis, misalignment in rad "
    "(each 0 to 0.2; default off). Drawn per vehicle id.",
)
@click.option(
    "--strain-gain-error",
    type=_Number(0.0, 0.2),
    default=0.0,
    show_default=True,
    help="Strain-gauge gain error (std) of the measured forces (0 to 0.2).",
)
@click.option(
    "--track-class",
    default="ore-high",
    show_default=True,
    help="Track quality: fra1..fra6, ore-low, ore-high.",
)
@click.option(
    "--drop-rate",
    type=_Number(0.0, 0.5),
    default=0.001,
    show_default=True,
    help="Fraction of sensor messages lost.",
)
@click.option(
    "--jitter-ms",
    type=_Number(0.0, 100.0),
    default=0.2,
    show_default=True,
    help="Standard deviation of the header-stamp jitter, 0 to 100 ms.",
)
@click.option("--vehicle-id", default="fals-01", show_default=True)
@click.option(
    "--route-id",
    help="Route id of the line (default: line-<8 hex digits> of its geometry, the same for "
    "every stretch of one line, another for another line). Never give one line's id to another.",
)
@click.option(
    "--strain-form",
    type=click.Choice(["bridge", "bend"]),
    default="bridge",
    show_default=True,
    help="How the instrumented wheelset's strain is logged: bridge (rotating bridge pairs "
    "a/b per section, /ws1_<side>/strain) or bend (one de-rotated, signed bending strain per "
    "section, /ws1_<side>/bending).",
)
@click.option("--json", "as_json", is_flag=True, help="Print a machine-readable summary.")
def simulate(
    out_dir: Path,
    rides: int,
    seed: int,
    duration: float,
    speed_kmh: str,
    speed_variation: float,
    encoding: str,
    vehicle_file: str | None,
    track_class: str,
    drop_rate: float,
    jitter_ms: float,
    vehicle_id: str,
    friction_coefficient: float | None,
    track_seed: int | None,
    track_offset_m: float,
    route_length_m: float | None,
    acc_errors: tuple[float, float, float] | None,
    strain_gain_error: float,
    route_id: str | None,
    strain_form: str,
    as_json: bool,
) -> None:
    """Simulate rides of the vehicle-track model and write them as MCAP logs with ground truth.

    Ride ids are <vehicle id>-<tag>-r<index>, the tag six hex digits of a hash of everything
    the rides are simulated from (seed, speeds, duration, line, stretch, vehicle, sensors):
    the same command gives the same ids and bytes, any other command other ids.
    """
    from axlebox.sim import SensorOptions, load_vehicle, simulate_fleet
    from axlebox.vehicle import BUILTIN_VEHICLES, builtin_vehicle

    if vehicle_file in BUILTIN_VEHICLES and not Path(vehicle_file).exists():
        vehicle = builtin_vehicle(vehicle_file)
    else:
        vehicle = load_vehicle(None if vehicle_file is None else Path(vehicle_file))
    if friction_coefficient is not None:
        vehicle = vehicle.updated({"suspension": {"friction_coefficient": friction_coefficient}})
    low, high = _parse_range(speed_kmh, name="--speed-kmh", bounds=(1.0, 200.0))
    scale, cross, misalign = acc_errors or (0.0, 0.0, 0.0)
    sensors = SensorOptions(
        drop_rate=drop_rate,
        jitter_s=jitter_ms * 1e-3,
        acc_scale_error=scale,
        acc_cross_axis=cross,
        acc_misalignment=misalign,
        strain_gain_error=strain_gain_error,
        strain_form=strain_form,
    )
    if route_id is not None and not route_id.strip():
        raise click.BadParameter("must not be empty", param_hint="--route-id")
    written = []
    with _progress(rides, "simulating") as advance:
        for path in simulate_fleet(
            out_dir,
            vehicle=vehicle,
            rides=rides,
            seed=seed,
            duration_s=duration,
            speed_kmh=(low, high),
            speed_variation=speed_variation,
            encoding=encoding,
            track_class=track_class,
            sensors=sensors,
            vehicle_id=vehicle_id,
            track_seed=track_seed,
            track_offset_m=track_offset_m,
            route_length_m=route_length_m,
            route_id=route_id,
        ):
            written.append(path)
            advance(path.name)
    routes = sorted({_simulated_route(p) for p in written})
    if as_json:
        click.echo(json.dumps({"rides": [str(p) for p in written], "routes": routes}, indent=2))
    else:
        click.echo(f"wrote {len(written)} rides to {out_dir} (route {', '.join(routes)})")


def _simulated_route(path: Path) -> str:
    """The route id recorded in a simulated ride's ``axlebox.ride`` metadata."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        for record in make_reader(f).iter_metadata():
            if record.name == "axlebox.ride":
                return str(record.metadata.get("route_id", ""))
    return ""


@cli.command()
@click.argument("rides", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option(
    "--out",
    "out_dir",
    type=click.Path(file_okay=False, path_type=Path),
    required=True,
    help="Directory for the Parquet ride tables (created if missing).",
)
@click.option(
    "--map",
    "mapping_file",
    type=click.Path(dir_okay=False, path_type=Path),
    help="TOML mapping of topics/fields to signals (default: the built-in rules).",
)
@click.option(
    "--rate",
    type=_Number(1.0, 10_000.0),
    default=150.0,
    show_default=True,
    help="Grid rate in Hz (1 to 10 000).",
)
@click.option(
    "--time-source",
    type=click.Choice(["header", "publish_time", "log_time"]),
    default="header",
    show_default=True,
    help="Which time stamps the samples.",
)
@click.option(
    "--max-gap",
    type=_Number(0.0, 3600.0),
    default=0.05,
    show_default=True,
    help="Gaps longer than this many seconds (or 2.5 periods) stay NaN (0 to 3600).",
)
@click.option(
    "--require",
    multiple=True,
    metavar="TOPIC",
    help="Refuse a ride without this topic (repeatable).",
)
@click.option("--strict", is_flag=True, help="Refuse any imperfect file, truncated ones too.")
@click.option(
    "--lenient", is_flag=True, help="Record recoverable problems in the report instead of failing."
)
@click.option("--json", "as_json", is_flag=True, help="Print a machine-readable summary.")
def ingest(
    rides: tuple[Path, ...],
    out_dir: Path,
    mapping_file: Path | None,
    rate: float,
    time_source: str,
    max_gap: float,
    require: tuple[str, ...],
    strict: bool,
    lenient: bool,
    as_json: bool,
) -> None:
    """Turn ride logs into Parquet ride tables on one uniform time grid.

    RIDES are MCAP files, rosbag2 bag directories (metadata.yaml and its split files, storage
    mcap or sqlite3: one ride each, its files in metadata order, message counts and times
    checked against metadata.yaml), rosbag2 .db3 files or ROS 1 .bag files. A ride is written
    to OUT/<file stem>.parquet (a bag directory: OUT/<its name>.parquet). A ride that no topic
    maps to a signal is refused.
    """
    import warnings

    from axlebox.ingest import IngestWarning, load_mapping, read_ride, ride_stem, write_ride_table

    if strict and lenient:
        raise click.UsageError("--strict and --lenient exclude each other")
    seen: dict[str, Path] = {}
    for src in rides:
        stem = ride_stem(src)
        if stem in seen:
            raise click.UsageError(
                f"{seen[stem]} and {src} would both write {out_dir / (stem + '.parquet')}"
            )
        seen[stem] = src
    check_not_inputs([out_dir / f"{s}.parquet" for s in seen], [*rides, mapping_file])
    mapping = load_mapping(mapping_file) if mapping_file is not None else None
    summary = []
    named: list[list[str]] = []  # per ride: "topic (type)" of its unmapped topics
    with _progress(len(rides), "ingesting") as advance:
        for src in rides:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", IngestWarning)
                table = read_ride(
                    src,
                    mapping=mapping,
                    rate_hz=rate,
                    time_source=time_source,
                    max_gap_s=max_gap,
                    strict=strict,
                    lenient=lenient,
                    require=require,
                )
            for w in caught:
                click.echo(f"axlebox: warning: {w.message}", err=True)
            try:
                out_dir.mkdir(parents=True, exist_ok=True)
            except OSError as err:
                raise click.ClickException(f"cannot create {out_dir}: {err}") from err
            out = write_ride_table(table, out_dir / f"{ride_stem(src)}.parquet")
            report = table.report
            named.append([f"{u['topic']} ({u['schema_name']})" for u in report["unmapped_topics"]])
            summary.append(
                {
                    "source": str(src),
                    "output": str(out),
                    "rows": len(table),
                    "signals": len(table.signals),
                    "problems": report["problems"],
                    "unmapped_topics": [u["topic"] for u in report["unmapped_topics"]],
                }
            )
            advance(src.name)
    if as_json:
        click.echo(json.dumps({"rides": summary}, indent=2))
    else:
        for s, unmapped in zip(summary, named, strict=True):
            click.echo(
                f"{s['source']} -> {s['output']}: {s['rows']} rows, {s['signals']} "
                f"signals, {len(s['problems'])} problems, "
                f"{len(s['unmapped_topics'])} unmapped topics"
            )
            for problem in s["problems"]:  # named, not only counted
                click.echo(f"  problem: {problem['kind']}: {problem['message']}")
            if unmapped:
                click.echo(f"  unmapped: {', '.join(unmapped)}")


def _split(values: tuple[str, ...]) -> list[str]:
    """Repeatable, comma-separated option values → one list."""
    return [v.strip() for item in values for v in item.split(",") if v.strip()]


_RIDES = click.argument("rides", nargs=-1, required=True, type=click.Path(path_type=Path))
_STATICS_VEHICLE = click.option(
    "--vehicle",
    "vehicle_file",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Vehicle TOML for the strain → force statics, and its calibration-rig [calibration] "
    "matrices (default: the vehicle each ride names). Strain: ws1_<side>.bend.{1,2} (signed "
    "sections, exact) or ws1_<side>.strain.{a1,b1,a2,b2} (rotating bridges, magnitudes).",
)


def _statics_vehicle(path: Path | None) -> Vehicle | None:
    """The ``--vehicle`` file, loaded (None: each ride's own vehicle)."""
    from axlebox.vehicle import load_vehicle

    return load_vehicle(path) if path is not None else None


@cli.command()
@_RIDES
@click.option(
    "--input",
    "inputs",
    multiple=True,
    required=True,
    metavar="SIGNAL[,SIGNAL…]",
    help="Signal(s) to reconstruct, e.g. ws1_left.force.z or truth.ws1_left.irr.z.",
)
@click.option(
    "--output",
    "outputs",
    multiple=True,
    metavar="SIGNAL[,SIGNAL…]",
    help="Acceleration(s) the models see: one per input for --method siso (default: "
    "the input's own axle box), or the channel set of the multi-channel methods "
    "(default: every accelerometer and the gyro).",
)
@click.option(
    "--out",
    "out_file",
    type=click.Path(dir_okay=False, path_type=Path),
    required=True,
    help="Model file to write (JSON).",
)
@click.option(
    "--method",
    "methods",
    multiple=True,
    type=click.Choice(FIT_METHODS),
    help="Candidate method(s), best cross-validated score kept per input (default: "
    f"{', '.join(DEFAULT_FIT_METHODS)}; siso where asked).",
)
@click.option(
    "--structure",
    "structures",
    multiple=True,
    type=click.Choice(SISO_STRUCTURES),
    help="Polynomial structures searched by --method siso (default: arx, oe).",
)
@click.option(
    "--invert",
    "invert_method",
    type=click.Choice(INVERT_METHODS),
    default="reflect",
    show_default=True,
    help="Stabilisation of the SISO inverse.",
)
@click.option(
    "--validation",
    "validation",
    multiple=True,
    metavar="RIDE_ID[,…]",
    help="Rides to validate on: a fixed split instead of cross-validation by whole rides.",
)
@_STATICS_VEHICLE
@click.option("--json", "as_json", is_flag=True, help="Print a machine-readable summary.")
def fit(
    rides: tuple[Path, ...],
    inputs: tuple[str, ...],
    outputs: tuple[str, ...],
    out_file: Path,
    methods: tuple[str, ...],
    structures: tuple[str, ...],
    invert_method: str,
    validation: tuple[str, ...],
    vehicle_file: Path | None,
    as_json: bool,
) -> None:
    """Identify, select and invert models that reconstruct INPUT signals from accelerations.

    RIDES are ride tables (.parquet) or ride logs, ingested on the fly: MCAP files, rosbag2
    bag directories (one ride each), rosbag2 .db3 files or ROS 1 .bag files.
    """
    from axlebox.process.fit import FitOptions
    from axlebox.process.pipeline import fit_files

    check_not_inputs([out_file], [*rides, vehicle_file])
    vehicle = _statics_vehicle(vehicle_file)
    chosen = methods or FitOptions().methods
    outs = _split(outputs)
    siso_only = set(chosen) == {"siso"}
    if outs and "siso" in chosen and not siso_only:
        raise click.UsageError(
            "--output means the SISO outputs with --method siso alone and the "
            "channel set otherwise: fit the two kinds separately"
        )
    if (structures or invert_method != "reflect") and "siso" not in chosen:
        raise click.UsageError("--structure and --invert apply to --method siso only")
    opts = FitOptions(
        methods=tuple(chosen),
        structures=tuple(structures or ("arx", "oe")),
        invert_method=invert_method,
    )
    with _progress(len(rides), "loading") as advance:
        model = fit_files(
            rides,
            out_file,
            targets=_split(inputs),
            outputs=outs or None if siso_only else None,
            channels=None if siso_only else outs or None,
            validation=_split(validation) or None,
            options=opts,
            progress=advance,
            vehicle=vehicle,
        )
    summary = {
        "model": str(out_file),
        "identification_rides": list(model.identification_rides),
        "validation_rides": list(model.validation_rides),
        "targets": [
            {
                "input": t.name,
                "method": t.method,
                "description": t.describe(),
                "pearson": t.validation["pearson"],
                "pearson_folds": t.validation.get("pearson_folds"),
                "pearson_std": t.validation.get("pearson_std"),
                "scheme": t.validation.get("scheme"),
                "structure": t.validation.get("structure"),
            }
            for t in model.targets
        ],
    }
    if as_json:
        click.echo(json.dumps(summary, indent=2))
        return
    scheme = model.targets[0].validation.get("scheme", "")
    how = (
        f"validated on {', '.join(model.validation_rides)}"
        if model.validation_rides
        else f"fitted on all {len(model.identification_rides)} rides, scores {scheme}"
    )
    click.echo(f"wrote {out_file}: {how}")
    for t in model.targets:
        spread = t.validation.get("pearson_std")
        pm = f" ± {100 * spread:.1f}" if spread else ""
        click.echo(
            f"  {t.name:28s} {t.describe()}: Pearson {100 * t.validation['pearson']:.1f}{pm} %"
        )


@cli.command()
@_RIDES
@click.option(
    "--model",
    "model_file",
    type=click.Path(dir_okay=False, path_type=Path),
    required=True,
    help="Model file from `axlebox fit`.",
)
@click.option(
    "--out",
    "out_dir",
    type=click.Path(file_okay=False, path_type=Path),
    required=True,
    help="Directory for the reconstruction tables (Parquet).",
)
@_STATICS_VEHICLE
@click.option("--json", "as_json", is_flag=True, help="Print scores as JSON.")
def reconstruct(
    rides: tuple[Path, ...],
    model_file: Path,
    out_dir: Path,
    vehicle_file: Path | None,
    as_json: bool,
) -> None:
    """Reconstruct forces and irregularities of RIDES from their accelerations alone.

    RIDES are ride tables (.parquet) or ride logs, ingested on the fly: MCAP files, rosbag2
    bag directories (one ride each), rosbag2 .db3 files or ROS 1 .bag files.
    """
    from axlebox.process.pipeline import reconstruct_files
    from axlebox.process.reconstruct import results_table

    vehicle = _statics_vehicle(vehicle_file)
    with _progress(len(rides), "reconstructing") as advance:
        done = reconstruct_files(rides, model_file, out_dir, progress=advance, vehicle=vehicle)
    if as_json:
        click.echo(
            json.dumps(
                {
                    "rides": [
                        {
                            "source": str(d.source),
                            "output": str(d.output),
                            "ride_id": d.ride_id,
                            "observable": d.observable,
                            "scores": [s.__dict__ for s in d.scores],
                        }
                        for d in done
                    ]
                },
                indent=2,
            )
        )
        return
    for d in done:
        click.echo(f"{d.source} -> {d.output}")
    scores = [s for d in done for s in d.scores]
    if scores:
        click.echo()
        click.echo(
            results_table(
                scores,
                title=f"Reconstructed vs reference, {len(done)} ride(s), Pearson correlation",
            )
        )


@cli.command()
@click.option(
    "--out",
    "out_dir",
    type=click.Path(file_okay=False, path_type=Path),
    default=Path("demo-output"),
    show_default=True,
)
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True)
def demo(out_dir: Path, seed: int) -> None:
    """The whole pipeline on a built-in simulated fleet, like the paper's experiment.

    Eight 20 s rides at 30–100 km/h (fit: four identify, four validate) and two 60 s test rides
    on another stretch of line at other speeds (reconstructed and scored). Writes the
    datasets, Rerun recordings and report.html (the page a nightly batch writes).
    """
    import time

    from axlebox.demo import run_full_demo

    t0 = time.perf_counter()
    result = run_full_demo(out_dir, seed=seed, say=lambda line: click.echo(line, err=True))
    click.echo(result.text)
    click.echo(f"\ndone in {time.perf_counter() - t0:.0f} s; everything is under {out_dir}/")


@cli.command()
@click.argument("logs", nargs=-1, required=True)
@click.option(
    "--model",
    "model_file",
    type=click.Path(dir_okay=False, path_type=Path),
    required=True,
    help="Model file from `axlebox fit`.",
)
@click.option(
    "--out",
    "out_dir",
    type=click.Path(file_okay=False, path_type=Path),
    required=True,
    help="Output directory: rides/, datasets/, viz/, manifest.jsonl, report.json, report.html.",
)
@click.option(
    "--workers",
    type=click.IntRange(1, 1024),
    help="Local worker processes, 1 to 1024 (default: CPU count).",
)
@click.option("--scheduler", metavar="ADDRESS", help="Run on this Dask scheduler instead.")
@click.option("--viz", is_flag=True, help="Also write a Rerun recording per ride.")
@click.option(
    "--viz-connect",
    metavar="URL",
    help="Also stream each ride's recording, as it is done, to the Rerun viewer or server at "
    "this gRPC URL (rerun+http://host:port/proxy; implies --viz; checked before any ride).",
)
@click.option(
    "--verify",
    is_flag=True,
    help="Hash every log (default: trust the manifest's hash while size and mtime are unchanged).",
)
@click.option("--json", "as_json", is_flag=True, help="Print the run report as JSON.")
def batch(
    logs: tuple[str, ...],
    model_file: Path,
    out_dir: Path,
    workers: int | None,
    scheduler: str | None,
    viz: bool,
    viz_connect: str | None,
    verify: bool,
    as_json: bool,
) -> None:
    """Process LOGS (files, directories, globs): ingest, reconstruct, export, every ride.

    Directories are searched for .mcap, .db3 and .bag files; a rosbag2 bag directory (one
    with metadata.yaml) is one ride, whose split files are not searched on their own.

    Writes report.json and report.html: a static page (opens from a file share, no network)
    with the rides ok/failed/skipped and their errors, validation scores, the worst D1
    segments per route and pass-to-pass plots.

    Resumable: rides already done with the same content, model, software and options are
    skipped; failed rides are tried again. A log whose size and modification time are what
    the manifest recorded keeps its recorded content hash, unless it changed within 2 s of
    being hashed; --verify hashes every log (a log changed with its mtime set back). A glob is
    expanded by axlebox when quoted.

    \b
    Exit codes:
      0  every ride done (or skipped as done before)
      1  some rides failed: listed, with their errors; all others are done
      2  the batch itself failed: no logs, bad model file, output directory in use or
         unwritable, Dask scheduler unreachable, the multi-pass tables failing,
         the --viz-connect viewer not answering
    """
    from axlebox.batch import run_batch

    try:
        report = run_batch(
            logs,
            model_file,
            out_dir,
            workers=workers,
            scheduler=scheduler,
            viz=viz,
            viz_connect=viz_connect,
            verify=verify,
            progress=lambda total: _progress(total, "batch"),
        )
    except AxleboxError as err:
        if click.get_current_context().find_root().params.get("debug"):
            raise
        click.echo(f"axlebox: error: {err}", err=True)
        sys.exit(2)
    click.echo(json.dumps(report.to_dict(), indent=2) if as_json else report.summary())
    sys.exit(report.exit_code)


@cli.command()
@_RIDES
@click.option(
    "--out",
    "out_dir",
    type=click.Path(file_okay=False, path_type=Path),
    help="Directory for the Rerun recordings, one <ride>.rrd each (created if missing); "
    "optional with --connect or --spawn.",
)
@click.option(
    "--model",
    "model_file",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Model file from `axlebox fit`: adds the model diagnostics.",
)
@click.option(
    "--connect",
    "connect_url",
    metavar="URL",
    help="Stream each ride live to a running Rerun viewer or server at this gRPC URL, "
    "e.g. rerun+http://127.0.0.1:9876/proxy (`rerun` opens a viewer there).",
)
@click.option(
    "--spawn",
    is_flag=True,
    help="Open a local Rerun viewer (or use the one on port 9876) and stream each ride to it.",
)
@click.option(
    "--timeout",
    "timeout_s",
    type=_Number(1.0, 3600.0),
    default=60.0,
    show_default=True,
    help="Seconds the viewer may take to receive one ride (1 to 3600).",
)
@click.option("--json", "as_json", is_flag=True, help="Print a machine-readable summary.")
def viz(
    rides: tuple[Path, ...],
    out_dir: Path | None,
    model_file: Path | None,
    connect_url: str | None,
    spawn: bool,
    timeout_s: float,
    as_json: bool,
) -> None:
    """Write a Rerun recording of each of RIDES, or stream it to a viewer.

    RIDES are ride tables (.parquet) or ride logs, ingested on the fly: MCAP files, rosbag2
    bag directories (one ride each), rosbag2 .db3 files or ROS 1 .bag files.

    Files open with `rerun FILE.rrd`. Streamed rides carry the same blueprint and recording
    ids (the ride id) as the files. A viewer URL where nothing answers is an error within
    seconds (exit 1), before any file is written.
    """
    if connect_url is not None and spawn:
        raise click.UsageError("--connect and --spawn exclude each other: give one")
    if out_dir is None and connect_url is None and not spawn:
        raise click.UsageError("give --out DIR, --connect URL or --spawn")
    from axlebox.viz import spawn_viewer, write_recordings
    from axlebox.viz.live import check_viewer

    if out_dir is not None:
        check_not_inputs([out_dir / f"{Path(r).stem}.rrd" for r in rides], [*rides, model_file])
    url = connect_url
    if url is not None:
        check_viewer(url)
    elif spawn:
        url = spawn_viewer()
    with _progress(len(rides), "recording" if out_dir is not None else "streaming") as advance:
        written = write_recordings(
            rides,
            out_dir,
            model_path=model_file,
            connect=url,
            timeout_s=timeout_s,
            progress=advance,
        )
    outputs = [str(o) for o in written] if out_dir is not None else [None] * len(rides)
    pairs = [
        {"source": str(s), "output": o, "viewer": url} for s, o in zip(rides, outputs, strict=True)
    ]
    if as_json:
        click.echo(json.dumps({"recordings": pairs}, indent=2))
        return
    for p in pairs:
        targets = [t for t in (p["output"], p["viewer"]) if t is not None]
        click.echo(f"{p['source']} -> {' and '.join(targets)}")


@cli.command("export")
@_RIDES
@click.option(
    "--out",
    "out_dir",
    type=click.Path(file_okay=False, path_type=Path),
    required=True,
    help="Dataset root: samples/, rides/, segments/, passes/, alignments/ (created if missing).",
)
@click.option(
    "--model",
    "model_file",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Model file from `axlebox fit`: reconstruct every ride with it first.",
)
@click.option(
    "--segment-m",
    type=_Number(1.0, 100_000.0),
    default=200.0,
    show_default=True,
    help="Track-segment length in m (e.g. 25 for peaks; 1 to 100 000).",
)
@click.option("--no-passes", is_flag=True, help="Skip the multi-pass tables of the routes.")
@click.option(
    "--on-conflict",
    type=click.Choice(["error", "replace", "rename"]),
    default="error",
    show_default=True,
    help="When a ride id of a vehicle is taken by another ride (another source log, by "
    "SHA-256; the same log again is always a replace): refuse and write nothing, overwrite "
    "it, or export under <ride id>-<8 hex digits of the log's SHA-256>.",
)
@click.option("--json", "as_json", is_flag=True, help="Print a machine-readable summary.")
def export_(
    rides: tuple[Path, ...],
    out_dir: Path,
    model_file: Path | None,
    segment_m: float,
    no_passes: bool,
    on_conflict: str,
    as_json: bool,
) -> None:
    """Write RIDES (reconstruction or ride tables, or ride logs) into Parquet datasets.

    Ride logs are ingested on the fly: MCAP files, rosbag2 bag directories (one ride each),
    rosbag2 .db3 files or ROS 1 .bag files. A dataset holds one ride per vehicle and ride id:
    exporting the same ride again replaces it; a different ride under a ride id the dataset
    (or another input) has is refused unless --on-conflict says otherwise.
    """
    from axlebox.export import export_files

    with _progress(len(rides), "exporting") as advance:
        done, passes = export_files(
            rides,
            out_dir,
            model=model_file,
            segment_m=segment_m,
            passes=not no_passes,
            progress=advance,
            on_conflict=on_conflict,
        )
    summary = {
        "dataset": str(out_dir),
        "rides": [
            {
                "source": str(d.source),
                "ride_id": d.ride_id,
                "route_id": d.route_id,
                "samples": d.samples,
                "reconstructed": d.reconstructed,
                "renamed_from": d.renamed_from,
                "files": [str(f) for f in d.files],
            }
            for d in done
        ],
        "passes": [str(p) for p in passes],
    }
    if as_json:
        click.echo(json.dumps(summary, indent=2))
        return
    for d in done:
        click.echo(f"{d.source} -> {d.ride_id}: {d.samples} samples")
        if d.renamed_from is not None:
            click.echo(
                f"axlebox: warning: {d.source}: ride id {d.renamed_from} is taken by another "
                f"ride; exported as {d.ride_id}",
                err=True,
            )
        if not d.reconstructed:
            click.echo(
                f"axlebox: warning: {d.source}: no reconstruction (give --model); "
                "its segments are empty",
                err=True,
            )
    click.echo(f"wrote {len(done)} rides and {len(passes)} pass files to {out_dir}")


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


def _warning_line(
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    file: Any = None,
    line: str | None = None,
) -> None:
    """Our warnings as one plain line on stderr (others keep Python's format)."""
    if issubclass(category, AxleboxWarning):
        click.echo(f"axlebox: warning: {message}", err=True)
    else:
        _python_showwarning(message, category, filename, lineno, file, line)


_python_showwarning = warnings.showwarning


def main() -> None:
    """Console-script entry point."""
    warnings.showwarning = _warning_line
    cli(prog_name="axlebox")


if __name__ == "__main__":
    main()

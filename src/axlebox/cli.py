"""The ``axlebox`` command line: parse, call the library, print. Nothing else lives here.

No verb writes over one of its inputs: each checks its outputs against everything it reads
(:func:`axlebox.paths.check_not_inputs`) before any work; ``export`` and ``batch``, whose
output names come from the data, do it in the library, as ``reconstruct`` does
(:func:`axlebox.process.pipeline.reconstruct_files`).

Library errors (:class:`axlebox.errors.AxleboxError`) become one line on stderr and exit code 1
(2 for usage errors, from click); ``--debug`` shows the traceback instead. Warnings of axlebox
(:class:`axlebox.errors.AxleboxWarning`) become one line ``axlebox: warning: …`` each
(:func:`_warnings_shown`). Options that several verbs share are made once (``_out_dir``,
``_json``, ``_model``, :func:`ingest_options`, the ``--quiet``/``--verbose`` pair).
"""

from __future__ import annotations

import contextlib
import functools
import json
import math
import sys
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

import click
from click.core import ParameterSource

from axlebox import __version__
from axlebox.errors import AxleboxError, AxleboxWarning
from axlebox.paths import check_not_inputs

if TYPE_CHECKING:
    from axlebox.ingest.options import IngestOptions
    from axlebox.process.reinstall import SensorTolerance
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
            with _warnings_shown():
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


@contextlib.contextmanager
def _warnings_shown() -> Iterator[None]:
    """The one warning display: each axlebox warning as it comes, one plain line on stderr
    (none with ``--quiet``); other warnings keep Python's format and filters."""
    python_show = warnings.showwarning

    def show(
        message: Warning | str,
        category: type[Warning],
        filename: str,
        lineno: int,
        file: Any = None,
        line: str | None = None,
    ) -> None:
        if not issubclass(category, AxleboxWarning):
            python_show(message, category, filename, lineno, file, line)
        elif _verbosity() >= 0:
            click.echo(f"axlebox: warning: {message}", err=True)

    with warnings.catch_warnings():
        warnings.simplefilter("always", AxleboxWarning)
        warnings.showwarning = show
        yield


_VERBOSITY = "axlebox.verbosity"


def _verbosity() -> int:
    """-1 with ``--quiet``, 1 with ``--verbose``, else 0 (outside a command: 0)."""
    ctx = click.get_current_context(silent=True)
    return int(ctx.meta.get(_VERBOSITY, 0)) if ctx is not None else 0


def _set_verbosity(ctx: click.Context, param: click.Parameter, value: bool) -> None:
    if not value:
        return
    level = -1 if param.name == "quiet" else 1
    if ctx.meta.get(_VERBOSITY, level) != level:
        raise click.UsageError("--quiet and --verbose exclude each other", ctx=ctx)
    ctx.meta[_VERBOSITY] = level


def _verbosity_options(f: Callable[..., Any]) -> Callable[..., Any]:
    """``--quiet`` / ``--verbose`` (every verb)."""
    f = click.option(
        "--verbose",
        "-v",
        is_flag=True,
        expose_value=False,
        callback=_set_verbosity,
        help="Say more: a line per file, ride or candidate, with times.",
    )(f)
    return click.option(
        "--quiet",
        "-q",
        is_flag=True,
        expose_value=False,
        callback=_set_verbosity,
        help="Only errors: no progress, no warnings, no summary (--json still prints).",
    )(f)


def _echo(text: str = "") -> None:
    """A result line on stdout (not with ``--quiet``)."""
    if _verbosity() >= 0:
        click.echo(text)


def _detail(text: str) -> None:
    """A ``--verbose`` line on stderr."""
    if _verbosity() > 0:
        click.echo(text, err=True)


def _warn(text: str) -> None:
    """A warning of the CLI itself, shown like the library's."""
    warnings.warn(text, AxleboxWarning, stacklevel=2)


def _out_dir(help: str, **kw: Any) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """``--out DIR`` (required unless ``kw`` says otherwise)."""
    kw.setdefault("required", True)
    return click.option(
        "--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), help=help, **kw
    )


def _model(help: str, **kw: Any) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """``--model FILE``."""
    return click.option(
        "--model", "model_file", type=click.Path(dir_okay=False, path_type=Path), help=help, **kw
    )


def _json(
    help: str = "Print a machine-readable summary.",
) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """``--json``."""
    return click.option("--json", "as_json", is_flag=True, help=help)


def _print_json(data: Any) -> None:
    click.echo(json.dumps(data, indent=2))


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


#: ``(parameter name, IngestOptions field)`` of the options :func:`ingest_options` adds
_INGEST_PARAMS = (
    ("mapping_file", "mapping"),
    ("rate", "rate_hz"),
    ("time_source", "time_source"),
    ("max_gap", "max_gap_s"),
    ("require", "require"),
    ("strict", "strict"),
    ("lenient", "lenient"),
)
_INGEST_OPTIONS = (
    click.option(
        "--map",
        "mapping_file",
        type=click.Path(dir_okay=False, path_type=Path),
        help="TOML mapping of topics/fields to signals (default: the built-in rules).",
    ),
    click.option(
        "--rate",
        type=_Number(1.0, 10_000.0),
        default=150.0,
        show_default=True,
        help="Grid rate in Hz (1 to 10 000).",
    ),
    click.option(
        "--time-source",
        type=click.Choice(["header", "publish_time", "log_time"]),
        default="header",
        show_default=True,
        help="Which time stamps the samples.",
    ),
    click.option(
        "--max-gap",
        type=_Number(0.0, 3600.0),
        default=0.05,
        show_default=True,
        help="Gaps longer than this many seconds (or 2.5 periods) stay NaN (0 to 3600).",
    ),
    click.option(
        "--require",
        multiple=True,
        metavar="TOPIC",
        help="Refuse a ride without this topic (repeatable).",
    ),
    click.option("--strict", is_flag=True, help="Refuse any imperfect file, truncated ones too."),
    click.option(
        "--lenient",
        is_flag=True,
        help="Record recoverable problems in the report instead of failing.",
    ),
)


_INGEST_GIVEN = "axlebox.ingest_given"


def _ingest_given(ctx: click.Context, values: dict[str, Any]) -> dict[str, Any]:
    """The ingest options given on the command line (or the environment), by field name."""
    given = {}
    for param, name in _INGEST_PARAMS:
        source = ctx.get_parameter_source(param)
        if source not in (None, ParameterSource.DEFAULT, ParameterSource.DEFAULT_MAP):
            value = values[param]
            given[name] = tuple(value) if name == "require" else value
    return given


def ingest_options(f: Callable[..., Any]) -> Callable[..., Any]:
    """Add the MCAP reading options (``--map``, ``--rate``, ``--time-source``, ``--max-gap``,
    ``--require``, ``--strict``, ``--lenient``) to a verb, which gets them as one checked
    :class:`axlebox.ingest.IngestOptions` in ``ingest``; the fields given on the command line
    are in ``ctx.meta[_INGEST_GIVEN]`` (for merging with a configuration file)."""

    @functools.wraps(f)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        from axlebox.ingest.options import IngestOptions

        ctx = click.get_current_context()
        values = {param: kwargs.pop(param) for param, _ in _INGEST_PARAMS}
        if values["strict"] and values["lenient"]:
            raise click.UsageError("--strict and --lenient exclude each other", ctx=ctx)
        given = _ingest_given(ctx, values)
        ctx.meta[_INGEST_GIVEN] = given
        kwargs["ingest"] = IngestOptions(**given)
        return f(*args, **kwargs)

    for option in reversed(_INGEST_OPTIONS):
        wrapper = option(wrapper)
    return wrapper


def _read_options(rides: Sequence[Path], ingest: IngestOptions) -> dict[str, Any]:
    """Keywords of the MCAP reader for ``rides``: the mapping loaded (checked) once; a
    warning when options are given but some inputs are ride tables, which they cannot change."""
    if not ingest.is_default:
        tables = [str(r) for r in rides if Path(r).suffix.lower() == ".parquet"]
        if tables:
            _warn(
                f"the ingest options apply to MCAP logs only; {', '.join(tables[:3])}"
                + (f" and {len(tables) - 3} more" if len(tables) > 3 else "")
                + " are ride tables, read as they were ingested"
            )
    return ingest.read_kwargs(mapping=ingest.rules() if ingest.mapping is not None else None)


@click.group(cls=_Verbs, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="axlebox")
@click.option("--debug", is_flag=True, help="Show tracebacks instead of one-line errors.")
def cli(debug: bool) -> None:
    """Wheel-rail contact forces and rail irregularities from axle-box accelerations."""


@cli.command()
@_out_dir("Directory for the MCAP ride logs (created if missing).")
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
@_json()
@_verbosity_options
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
    t0 = time.perf_counter()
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
            _detail(f"{path}: {time.perf_counter() - t0:.1f} s")
            t0 = time.perf_counter()
    routes = sorted({_simulated_route(p) for p in written})
    if as_json:
        _print_json({"rides": [str(p) for p in written], "routes": routes})
    else:
        _echo(f"wrote {len(written)} rides to {out_dir} (route {', '.join(routes)})")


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
@_out_dir("Directory for the Parquet ride tables (created if missing).")
@ingest_options
@_json()
@_verbosity_options
def ingest(rides: tuple[Path, ...], out_dir: Path, ingest: IngestOptions, as_json: bool) -> None:
    """Turn ride logs into Parquet ride tables on one uniform time grid.

    RIDES are MCAP files, rosbag2 bag directories (metadata.yaml and its split files, storage
    mcap or sqlite3: one ride each, its files in metadata order, message counts and times
    checked against metadata.yaml), rosbag2 .db3 files or ROS 1 .bag files. A ride is written
    to OUT/<file stem>.parquet (a bag directory: OUT/<its name>.parquet). A ride that no topic
    maps to a signal is refused.
    """
    from axlebox.ingest import ingest_file, ride_stem

    seen: dict[str, Path] = {}
    for src in rides:
        stem = ride_stem(src)
        if stem in seen:
            raise click.UsageError(
                f"{seen[stem]} and {src} would both write {out_dir / (stem + '.parquet')}"
            )
        seen[stem] = src
    check_not_inputs([out_dir / f"{s}.parquet" for s in seen], [*rides, ingest.mapping])
    options = _read_options(rides, ingest)
    sizes = [_size(src) for src in rides]
    done = []
    with _progress(sum(sizes), "ingesting", unit="bytes", items=len(rides)) as bar:
        for src, size in zip(rides, sizes, strict=True):
            t0 = time.perf_counter()
            moved = functools.partial(_bytes_read, bar, bar.completed)
            done.append(ingest_file(src, out_dir, **options, progress=moved))
            bar.advance(src.name, moved.args[1] + size - bar.completed)
            seconds = time.perf_counter() - t0
            _detail(
                f"{src}: {size / 1e6:.1f} MB in {seconds:.2f} s "
                f"({size / 1e6 / max(seconds, 1e-9):.0f} MB/s), {done[-1].rows} rows"
            )
    if as_json:
        _print_json({"rides": [d.to_dict() for d in done]})
        return
    for d in done:
        _echo(
            f"{d.source} -> {d.output}: {d.rows} rows, {d.signals} "
            f"signals, {len(d.problems)} problems, "
            f"{len(d.unmapped_topics)} unmapped topics"
        )
        for problem in d.problems:  # named, not only counted
            _echo(f"  problem: {problem['kind']}: {problem['message']}")
        if d.unmapped_topics:
            named = (f"{t} ({k})" for t, k in zip(d.unmapped_topics, d.unmapped_types, strict=True))
            _echo(f"  unmapped: {', '.join(named)}")


def _bytes_read(bar: _progress, base: int, n: int, _size: int) -> None:
    bar.update(base + n)


def _size(path: Path) -> int:
    """A ride's size in bytes for the progress bar: its file's, or its bag's files' (0 when
    it cannot be read: the reader says why)."""
    from axlebox.ingest import source_files

    try:
        return sum(f.stat().st_size for f in source_files(path))
    except (OSError, AxleboxError):
        return 0


def _timed(advance: Callable[[str], None]) -> Callable[[str], None]:
    """``advance``, with a ``--verbose`` line per item and its time."""
    t0 = time.perf_counter()

    def done(item: str) -> None:
        nonlocal t0
        advance(item)
        _detail(f"{item}: {time.perf_counter() - t0:.2f} s")
        t0 = time.perf_counter()

    return done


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


def _sensor_tolerance(text: str) -> SensorTolerance:
    """``--sensor-tolerance SCALE,CROSS,ROTATION`` as a checked tolerance."""
    from axlebox.errors import InputError
    from axlebox.process.reinstall import SensorTolerance

    try:
        scale, cross, rotation = (float(x) for x in text.split(","))
    except ValueError:
        raise click.BadParameter(
            f"expected three numbers SCALE,CROSS,ROTATION, got {text!r}",
            param_hint="'--sensor-tolerance'",
        ) from None
    try:
        return SensorTolerance(scale=scale, cross_axis=cross, misalignment=rotation)
    except InputError as err:
        raise click.BadParameter(str(err), param_hint="'--sensor-tolerance'") from None


def _corners(text: str) -> tuple[float, ...]:
    """``--force-highpass HZ[,HZ…]`` as the corners to try."""
    try:
        corners = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise click.BadParameter(
            f"expected corners in Hz separated by commas, got {text!r}",
            param_hint="'--force-highpass'",
        ) from None
    if not all(c > 0 for c in corners) or len(set(corners)) != len(corners):
        raise click.BadParameter(
            f"expected distinct positive corners, got {text!r}", param_hint="'--force-highpass'"
        )
    return corners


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
@click.option(
    "--blend/--no-blend",
    default=True,
    show_default=True,
    help="Also try weighted means of two methods' inverses per input, kept where they score best.",
)
@click.option(
    "--sensor-tolerance",
    "sensor_tolerance",
    default="0.02,0.01,0.01",
    show_default=True,
    metavar="SCALE,CROSS,ROTATION",
    help="Accelerometer tolerances the ±1.96 σ band allows for a re-installed sensor set: "
    "standard deviations of the scale error, the cross-axis sensitivity and the mounting "
    "rotation (rad); 0,0,0 for a band valid only for the identification rides' sensors.",
)
@click.option(
    "--force-highpass",
    "force_highpass",
    default="0.3,0.2",
    show_default=True,
    metavar="HZ[,HZ…]",
    help="High-pass corners of the integrators tried for force inputs, the best held-out "
    "score kept (irregularities: 0.3 Hz). 0.3 alone: one set of integrals for every input, "
    "a cheaper reconstruction.",
)
@_STATICS_VEHICLE
@ingest_options
@_json()
@_verbosity_options
def fit(
    rides: tuple[Path, ...],
    inputs: tuple[str, ...],
    outputs: tuple[str, ...],
    out_file: Path,
    methods: tuple[str, ...],
    structures: tuple[str, ...],
    invert_method: str,
    validation: tuple[str, ...],
    blend: bool,
    sensor_tolerance: str,
    force_highpass: str,
    vehicle_file: Path | None,
    ingest: IngestOptions,
    as_json: bool,
) -> None:
    """Identify, select and invert models that reconstruct INPUT signals from accelerations.

    RIDES are ride tables (.parquet) or ride logs, ingested on the fly: MCAP files, rosbag2
    bag directories (one ride each), rosbag2 .db3 files or ROS 1 .bag files.
    """
    from axlebox.process.fit import FitOptions
    from axlebox.process.pipeline import fit_files

    check_not_inputs([out_file], [*rides, vehicle_file, ingest.mapping])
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
        blend=blend,
        sensor_tolerance=_sensor_tolerance(sensor_tolerance),
        force_highpass_hz=_corners(force_highpass),
    )
    read = _read_options(rides, ingest)
    with contextlib.ExitStack() as stack:
        loading = stack.enter_context(_progress(len(rides), "loading"))
        search: _progress | None = None
        t0 = time.perf_counter()

        def loaded(name: str) -> None:
            nonlocal t0
            loading(name)
            _detail(f"loaded {name} in {time.perf_counter() - t0:.2f} s")
            t0 = time.perf_counter()

        def scored(done: int, total: int, what: str) -> None:
            nonlocal search, t0
            if search is None:  # the rides are loaded: the search begins
                loading.__exit__(None, None, None)
                search = stack.enter_context(_progress(total, "fitting"))
            search(what)
            _detail(f"candidate {done}/{total} {what}: {time.perf_counter() - t0:.2f} s")
            t0 = time.perf_counter()

        model = fit_files(
            rides,
            out_file,
            targets=_split(inputs),
            outputs=outs or None if siso_only else None,
            channels=None if siso_only else outs or None,
            validation=_split(validation) or None,
            options=opts,
            progress=loaded,
            vehicle=vehicle,
            search_progress=scored,
            **read,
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
        _print_json(summary)
        return
    scheme = model.targets[0].validation.get("scheme", "")
    how = (
        f"validated on {', '.join(model.validation_rides)}"
        if model.validation_rides
        else f"fitted on all {len(model.identification_rides)} rides, scores {scheme}"
    )
    _echo(f"wrote {out_file}: {how}")
    for t in model.targets:
        spread = t.validation.get("pearson_std")
        pm = f" ± {100 * spread:.1f}" if spread else ""
        _echo(f"  {t.name:28s} {t.describe()}: Pearson {100 * t.validation['pearson']:.1f}{pm} %")


@cli.command()
@_RIDES
@_model(
    "Model file from `axlebox fit`; repeat it for one model per build or load state (each "
    "ride goes through the first whose identification domain holds it, else the first).",
    required=True,
    multiple=True,
)
@_out_dir("Directory for the reconstruction tables (Parquet).")
@_STATICS_VEHICLE
@ingest_options
@_json("Print scores as JSON.")
@_verbosity_options
def reconstruct(
    rides: tuple[Path, ...],
    model_file: tuple[Path, ...],
    out_dir: Path,
    vehicle_file: Path | None,
    ingest: IngestOptions,
    as_json: bool,
) -> None:
    """Reconstruct forces and irregularities of RIDES from their accelerations alone.

    RIDES are ride tables (.parquet) or ride logs, ingested on the fly: MCAP files, rosbag2
    bag directories (one ride each), rosbag2 .db3 files or ROS 1 .bag files.
    """
    from axlebox.process.pipeline import reconstruct_files
    from axlebox.process.reconstruct import results_table

    vehicle = _statics_vehicle(vehicle_file)
    read = _read_options(rides, ingest)
    with _progress(len(rides), "reconstructing") as advance:
        done = reconstruct_files(
            rides, model_file, out_dir, progress=_timed(advance), vehicle=vehicle, **read
        )
    if as_json:
        _print_json({"rides": [d.to_dict() for d in done]})
        return
    for d in done:
        _echo(f"{d.source} -> {d.output}")
    scores = [s for d in done for s in d.scores]
    if scores:
        _echo()
        _echo(
            results_table(
                scores,
                title=f"Reconstructed vs reference, {len(done)} ride(s), Pearson correlation",
            )
        )


@cli.command()
@_out_dir(
    "Directory for everything the demo writes.",
    default=Path("demo-output"),
    required=False,
    show_default=True,
)
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True)
@_verbosity_options
def demo(out_dir: Path, seed: int) -> None:
    """The whole pipeline on a built-in simulated fleet, like the paper's experiment.

    Eight 20 s rides at 30–100 km/h (fit: four identify, four validate) and two 60 s test rides
    on another stretch of line at other speeds (reconstructed and scored). Writes the
    datasets, Rerun recordings and report.html (the page a nightly batch writes).
    """
    from axlebox.demo import run_full_demo

    t0 = time.perf_counter()
    t_step = time.perf_counter()

    def say(line: str) -> None:
        nonlocal t_step
        _detail(f"  ({time.perf_counter() - t_step:.1f} s)")
        t_step = time.perf_counter()
        if _verbosity() >= 0:
            click.echo(line, err=True)

    result = run_full_demo(out_dir, seed=seed, say=say)
    _echo(result.text)
    _echo(f"\ndone in {time.perf_counter() - t0:.0f} s; everything is under {out_dir}/")


#: ``batch`` parameters a configuration file may set: parameter name → BatchConfig field
_BATCH_KEYS = {
    "logs": "logs",
    "model_file": "model",
    "out_dir": "out",
    "workers": "workers",
    "max_memory": "max_memory_gb",
    "scheduler": "scheduler",
    "viz": "viz",
    "viz_connect": "viz_connect",
    "verify": "verify",
    "segment_m": "segment_m",
}


def _batch_failed(err: AxleboxError, *, debug: bool) -> NoReturn:
    """The batch failed as a whole (configuration, model, output directory …): one line on
    stderr and exit code 2 — 1 means some rides failed; ``--debug`` raises instead."""
    if debug:
        raise err
    click.echo(f"axlebox: error: {err}", err=True)
    sys.exit(2)


@cli.command()
@click.argument("logs", nargs=-1, metavar="LOGS...")
@click.option(
    "--config",
    "config_file",
    type=click.Path(dir_okay=False, path_type=Path),
    help="TOML configuration file (keys below); flags given here override it.",
)
@_model(
    "Model file from `axlebox fit`; repeat it for one model per build or load state (each "
    "ride goes through the first whose identification domain holds it, else the first).",
    multiple=True,
)
@_out_dir(
    "Output directory: datasets/, viz/, manifest.jsonl, report.json, report.html.",
    required=False,
)
@click.option(
    "--workers",
    type=click.IntRange(1, 1024),
    help="Local worker processes, 1 to 1024 (default: CPU count).",
)
@click.option(
    "--max-memory",
    type=_Number(0.1, 1e6),
    metavar="GB",
    help="Memory the batch may take on this machine, GB: its workers, forkserver and itself "
    "(default: 80 % of what is available at the start). A ride is held whole on its worker, "
    "~60 bytes per message: rides wait for room, one larger than this runs alone.",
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
@click.option(
    "--segment-m",
    type=_Number(1.0, 100_000.0),
    default=200.0,
    show_default=True,
    help="Track-segment length of the export in m (1 to 100 000).",
)
@ingest_options
@_json("Print the run report as JSON.")
@_verbosity_options
def batch(
    logs: tuple[str, ...],
    config_file: Path | None,
    model_file: tuple[Path, ...],
    out_dir: Path | None,
    workers: int | None,
    max_memory: float | None,
    scheduler: str | None,
    viz: bool,
    viz_connect: str | None,
    verify: bool,
    segment_m: float,
    ingest: IngestOptions,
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
    expanded by axlebox when quoted. The MCAP reading options (--map, --rate, ...) apply to
    every log; the mapping file must be at the same path on every Dask worker.

    \b
    --config FILE: a TOML file with any of the keys
      logs = ["/data/logs"]  model = "model.json"  out = "/data/axlebox"
      workers = 16  max_memory_gb = 48  scheduler = "tcp://head:8786"  viz = true
      verify = false  viz_connect = "rerun+http://host:9876/proxy"  segment_m = 200.0
      [ingest] mapping, rate_hz, time_source, max_gap_s, strict, lenient, require
      [thresholds.D1] std_m = 0.002, mean_to_peak_m = 0.010  (also D2, D3)

    Relative paths in the file are relative to the file's directory. A flag given on the
    command line overrides the file's value; LOGS given replace the file's logs. The
    effective configuration is stored in report.json ("config").

    \b
    Exit codes:
      0  every ride done (or skipped as done before)
      1  some rides failed: listed, with their errors; all others are done
      2  the batch itself failed: no logs, bad model, mapping or configuration file, output
         directory in use or unwritable, Dask scheduler unreachable, the multi-pass tables
         failing, the --viz-connect viewer not answering
    """
    import dataclasses

    from axlebox.batch import run_batch
    from axlebox.batch.config import BatchConfig, load_batch_config

    ctx = click.get_current_context()
    debug = ctx.find_root().params.get("debug")
    try:
        config, _ = load_batch_config(config_file) if config_file else (BatchConfig(), None)
        given = {
            field: ctx.params[param]
            for param, field in _BATCH_KEYS.items()
            # LOGS by its value: click < 8.3 marks an absent variadic argument as given
            if param != "logs"
            and ctx.get_parameter_source(param)
            not in (None, ParameterSource.DEFAULT, ParameterSource.DEFAULT_MAP)
        }
        if logs:
            given["logs"] = tuple(logs)
        config = dataclasses.replace(
            config, **given, ingest=config.ingest.replace(**ctx.meta[_INGEST_GIVEN])
        )
    except AxleboxError as err:
        _batch_failed(err, debug=bool(debug))
    for param, field in (("logs", "logs"), ("model_file", "model"), ("out_dir", "out")):
        if not getattr(config, field):
            hint = next(p for p in ctx.command.params if p.name == param)
            if config_file is None:
                raise click.MissingParameter(ctx=ctx, param=hint)
            what = "argument 'LOGS...'" if param == "logs" else f"option '--{field}'"
            raise click.UsageError(
                f"Missing {what}: give it here or as {field!r} in {config_file}", ctx=ctx
            )
    assert config.model and config.out is not None
    t_start = time.perf_counter()

    def progress(total: int) -> _progress:
        def done(item: str) -> None:
            _detail(f"{item}: done after {time.perf_counter() - t_start:.1f} s")

        return _progress(total, "batch", after=done)

    try:
        report = run_batch(
            config.logs,
            config.model,
            config.out,
            workers=config.workers,
            max_memory_gb=config.max_memory_gb,
            scheduler=config.scheduler,
            viz=config.viz,
            viz_connect=config.viz_connect,
            verify=config.verify,
            segment_m=config.segment_m,
            ingest=config.ingest,
            thresholds=config.thresholds,
            config_file=config.source,
            progress=progress,
        )
    except AxleboxError as err:
        _batch_failed(err, debug=bool(debug))
    if as_json:
        _print_json(report.to_dict())
    else:
        _echo(report.summary())
        if _verbosity() > 0:
            for r in report.results:
                stages = ", ".join(f"{k} {v:.2f} s" for k, v in r.timings.items())
                _detail(f"{r.source}: {r.status} ({stages or 'no stage ran'})")
    sys.exit(report.exit_code)


@cli.command()
@_RIDES
@_out_dir(
    "Directory for the Rerun recordings, one <ride>.rrd each (created if missing); "
    "optional with --connect or --spawn.",
    required=False,
)
@_model("Model file from `axlebox fit`: adds the model diagnostics.")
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
@ingest_options
@_json()
@_verbosity_options
def viz(
    rides: tuple[Path, ...],
    out_dir: Path | None,
    model_file: Path | None,
    connect_url: str | None,
    spawn: bool,
    timeout_s: float,
    ingest: IngestOptions,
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
        check_not_inputs(
            [out_dir / f"{Path(r).stem}.rrd" for r in rides],
            [*rides, model_file, ingest.mapping],
        )
    read = _read_options(rides, ingest)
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
            progress=_timed(advance),
            **read,
        )
    outputs = [str(o) for o in written] if out_dir is not None else [None] * len(rides)
    pairs = [
        {"source": str(s), "output": o, "viewer": url} for s, o in zip(rides, outputs, strict=True)
    ]
    if as_json:
        _print_json({"recordings": pairs})
        return
    for p in pairs:
        targets = [t for t in (p["output"], p["viewer"]) if t is not None]
        _echo(f"{p['source']} -> {' and '.join(targets)}")


@cli.command("export")
@_RIDES
@_out_dir("Dataset root: samples/, rides/, segments/, passes/, alignments/ (created if missing).")
@_model("Model file from `axlebox fit`: reconstruct every ride with it first.")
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
@ingest_options
@_json()
@_verbosity_options
def export_(
    rides: tuple[Path, ...],
    out_dir: Path,
    model_file: Path | None,
    segment_m: float,
    no_passes: bool,
    on_conflict: str,
    ingest: IngestOptions,
    as_json: bool,
) -> None:
    """Write RIDES (reconstruction or ride tables, or ride logs) into Parquet datasets.

    Ride logs are ingested on the fly: MCAP files, rosbag2 bag directories (one ride each),
    rosbag2 .db3 files or ROS 1 .bag files. A dataset holds one ride per vehicle and ride id:
    exporting the same ride again replaces it; a different ride under a ride id the dataset
    (or another input) has is refused unless --on-conflict says otherwise.
    """
    from axlebox.export import export_files

    read = _read_options(rides, ingest)
    with _progress(len(rides), "exporting") as advance:
        done, passes = export_files(
            rides,
            out_dir,
            model=model_file,
            segment_m=segment_m,
            passes=not no_passes,
            progress=_timed(advance),
            on_conflict=on_conflict,
            **read,
        )
    if as_json:
        _print_json(
            {
                "dataset": str(out_dir),
                "rides": [d.to_dict() for d in done],
                "passes": [str(p) for p in passes],
            }
        )
        return
    for d in done:
        _echo(f"{d.source} -> {d.ride_id}: {d.samples} samples")
        if d.renamed_from is not None:
            _warn(
                f"{d.source}: ride id {d.renamed_from} is taken by another ride; exported as "
                f"{d.ride_id}"
            )
        if not d.reconstructed:
            _warn(f"{d.source}: no reconstruction (give --model); its segments are empty")
    _echo(f"wrote {len(done)} rides and {len(passes)} pass files to {out_dir}")


class _progress:
    """A rich progress bar on a terminal, plain lines otherwise, nothing with ``--quiet``.

    Called with an item's name, it counts that item done (``advance``); ``update`` moves the
    bar within an item (bytes read, candidates scored) and prints nothing off a terminal.
    ``unit="bytes"`` counts ``total`` bytes over ``items`` items (the plain lines count items).
    """

    def __init__(
        self,
        total: int,
        label: str,
        *,
        unit: str = "",
        items: int | None = None,
        after: Callable[[str], None] | None = None,
    ) -> None:
        self.after = after
        self.total = total
        self.label = label
        self.unit = unit
        self.items = total if items is None else items
        self.done = 0  # items
        self.completed = 0  # units of total
        self._bar: Any = None

    def __enter__(self) -> _progress:
        if _verbosity() >= 0 and sys.stderr.isatty():
            from rich.progress import (
                BarColumn,
                DownloadColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeRemainingColumn,
                TransferSpeedColumn,
            )

            columns: list[Any] = [TextColumn("{task.description}"), BarColumn()]
            if self.unit == "bytes":
                columns += [DownloadColumn(), TransferSpeedColumn()]
            else:
                columns.append(MofNCompleteColumn())
            columns.append(TimeRemainingColumn())
            self._bar = Progress(*columns, transient=True)
            self._bar.start()
            self._task = self._bar.add_task(self.label, total=self.total)
        return self

    def __call__(self, item: str) -> None:
        self.advance(item)

    def advance(self, item: str, amount: int = 1) -> None:
        """One more item done (``amount`` units of the total)."""
        self.done += 1
        self.completed += amount
        if self._bar is not None:
            self._bar.update(
                self._task, completed=self.completed, description=f"{self.label} {item}"
            )
        elif _verbosity() >= 0:
            click.echo(f"{self.label} {self.done}/{self.items} {item}", err=True)
        if self.after is not None:
            self.after(item)

    def update(self, completed: int, total: int | None = None, item: str | None = None) -> None:
        """Move the bar to ``completed`` (and ``total``) within an item; no plain line."""
        self.completed = completed
        if total is not None:
            self.total = total
        if self._bar is not None:
            extra = {} if item is None else {"description": f"{self.label} {item}"}
            self._bar.update(self._task, completed=completed, total=self.total, **extra)

    def __exit__(self, *exc: object) -> None:
        if self._bar is not None:
            self._bar.stop()
            self._bar = None


def main() -> None:
    """Console-script entry point (also ``python -m axlebox``)."""
    cli(prog_name="axlebox")


if __name__ == "__main__":
    main()

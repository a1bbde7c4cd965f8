"""The ``esp`` command line (typer, in plain click formatting: compact on an 80-column terminal)."""

from __future__ import annotations

import atexit
import gc
import math
import os
import shutil
import sys
from pathlib import Path
from typing import Annotated

import typer
from typer.core import TyperGroup

from .constants import G
from .errors import InputError, require_text_path

HELP = (
    "esp: a stand-alone Electronic Stability Program for vehicle simulation, its vehicle plant and the "
    "standard maneuvers that judge it. Start with 'esp list', 'esp run' and 'esp report results'."
)


class _Commands(TyperGroup):
    """The command group, refusing an argument that is not UTF-8 before any command runs."""

    def parse_args(self, ctx: typer.Context, args: list[str]) -> list[str]:
        rest = super().parse_args(ctx, args)  # first: `esp --help` and `--version` answer as ever
        _check_arguments_are_text(args)  # the arguments given, not sys.argv (app([...]) in a script)
        return rest


# Plain help (no rich panels): options with their metavars fit 80 columns, and brackets such as
# "[dask]" are not eaten as markup.
app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help=HELP,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
    cls=_Commands,
)
# At exit Python's finalisation runs full garbage collections over every object still alive
# (about 150 000 after a one-run `esp run`, with numba and pyarrow loaded): 0.17-0.19 s of its
# 1.3 s, measured. The process is ending; frozen objects are left out of those collections (the
# handler runs after every handler registered later, so theirs still see a live interpreter).
# So nothing may rely on the collector at exit: an unclosed file held in a reference cycle would
# lose its buffer; every store and report write is closed (and renamed) before its call returns.
atexit.register(gc.freeze)


def _fail(exc: InputError | OSError) -> None:
    if isinstance(exc, OSError):  # a path that cannot be written or read: say which, no traceback
        where = exc.filename or "<path>"
        typer.echo(f"error: {where}: {exc.strerror or exc}", err=True)
    else:
        typer.echo(_error_lines(exc), err=True)
    raise typer.Exit(code=2)


def _error_lines(exc: InputError) -> str:
    """Each of a file's errors on a line of its own, each starting with ``error:`` (grep counts them)."""
    return "\n".join(f"error: {line}" for line in exc.message.splitlines())


def _version(value: bool) -> None:
    if value:
        from . import __version__

        typer.echo(f"esp {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version.")
    ] = False,
) -> None:
    """Options common to every command (the help text is HELP)."""


def _check_arguments_are_text(arguments: list[str]) -> None:
    """Refuse an argument that is not UTF-8 (a file name of other bytes, which Python hands on as
    surrogate escapes): before, a traceback at a run's first write or a report's first read."""
    try:
        for argument in arguments:
            require_text_path(argument)
    except InputError as exc:
        _fail(exc)


def _vehicle_summary(path: Path) -> str:
    from .jit import interpreted
    from .vehicle.linear import SingleTrack
    from .vehicle.model import read_vehicle, static_cornering_stiffness

    vehicle, plant = read_vehicle(path)  # validated as a run would, without loading numba
    if vehicle.esp.signals == "estimated":  # the ESP reads its sensors every sample: their timing must fit
        from .config.sensors import timing_errors

        problem = timing_errors(vehicle.sensors, vehicle.esp.sample_time)
        if problem:
            field_name, reason = problem.split(": ", 1)
            raise InputError(path, field_name, f"{reason} (esp.sample_time; the ESP reads its sensors every sample)")
    from .esp.params import EspParamError, car_data
    from .esp.params import characteristic_speed as esp_characteristic_speed

    with interpreted():  # figures to print: the plain-Python tyre functions give them
        c_f, c_r = static_cornering_stiffness(plant)
    try:  # the ESP's reference needs v_ch: an oversteering car must give it in its esp section
        # the car data of suites.execute.car_data_of: the data sheet and the axle stiffnesses
        esp_characteristic_speed(car_data(vehicle, c_f, c_r), vehicle.esp)
    except EspParamError as exc:
        raise InputError(path, exc.field, f"{exc.reason} (runs without ESP work; the ESP variants need it)") from None
    g = vehicle.geometry
    st = SingleTrack(vehicle.masses.mass, g.cg_to_front_axle, g.cg_to_rear_axle, c_f, c_r)
    front = 100 * g.cg_to_rear_axle / g.wheelbase
    eg = math.degrees(st.understeer_gradient) * G  # deg/g at the road wheels
    return (
        f"{path}: vehicle '{vehicle.name}': {vehicle.masses.mass:.0f} kg, wheelbase {g.wheelbase:.3f} m, "
        f"axle load {front:.0f}:{100 - front:.0f}, {vehicle.powertrain.driven_axle}-wheel drive, "
        f"C_F {c_f / 1e3:.0f} kN/rad, C_R {c_r / 1e3:.0f} kN/rad, "
        f"linear single-track understeer gradient {eg:.2f} deg/g, v_ch {st.characteristic_speed * 3.6:.0f} km/h"
    )


def _maneuver_summary(path: Path, data: dict) -> str:
    from .config.loader import validate
    from .config.maneuver import Maneuver
    from .maneuvers import registry

    registry.names()  # every registered maneuver type's name is a valid `type`
    m = validate(Maneuver, data, path)
    steering = "path follower" if m.driver.path_follower else "open loop"
    if m.driver.path_follower:
        pf = m.driver.path_follower
        steering += f" (preview {pf.preview:.2f} s, {math.degrees(pf.steer_rate_limit):.0f} deg/s)"
    return f"{path}: maneuver '{m.name}': {m.type} at {m.speed * 3.6:.0f} km/h, mu {m.road.mu:g}, {steering}"


def _tyre_summary(path: Path) -> str:
    """A Magic Formula property file, read and built as a vehicle file's tyre would be."""
    from .vehicle.tir import mf_version, read_tir
    from .vehicle.tyre import load_tyre

    tir = read_tir(path)
    nompres = float(tir.get("NOMPRES", 0.0)) if not isinstance(tir.get("NOMPRES"), str) else 0.0
    tyre = load_tyre(path, nompres / 1e5, {})  # at its nominal pressure, unscaled
    version = mf_version(tir)
    pressure = "no pressure dependency (MF 5.2)" if version == "5.2" else f"nominal pressure {nompres / 1e5:.2f} bar"
    return (
        f"{path}: tyre property file, Magic Formula {version}: F_z0 {tyre.FZ0:.0f} N, "
        f"unloaded radius {tyre.R0:.4f} m, {pressure}, "
        f"peak friction x {tir.get('PDX1', float('nan')):.3g}, y {tir.get('PDY1', float('nan')):.3g} (PDX1, PDY1)"
    )


def _table_summary(path: Path) -> str:
    from .desired_table import read_table

    table, info = read_table(path)
    return (
        f"{path}: desired-value table of '{info.get('vehicle')}': {table.speeds.size} speeds "
        f"({table.speeds[0] * 3.6:.0f}-{table.speeds[-1] * 3.6:.0f} km/h) x {table.swas.size} angles, "
        f"mu {info.get('mu')}, vehicle hash {str(info.get('vehicle_hash'))[:12]}"
    )


def _suite_summary(path: Path) -> str:
    from .suites import plan

    specs = plan(path)
    return f"{path}: suite: {len(specs)} run specifications (series expand further when run)"


def _bundled_or_path(path: Path) -> Path:
    """A file as given, or a bundled maneuver, suite or vehicle by the name `esp run` accepts."""
    if path.exists() or path.suffix or len(path.parts) > 1:
        return path
    from .bundled import resolve_vehicle
    from .suites import resolve_maneuver

    for resolve in (resolve_maneuver, resolve_vehicle):
        try:
            return Path(resolve(str(path)))
        except InputError:
            continue
    return path


@app.command()
def check(
    files: Annotated[
        list[Path],
        typer.Argument(
            metavar="FILE|NAME...",
            help="Vehicle, maneuver or suite YAML files (or bundled names), .tir tyre files, tables.",
        ),
    ],
) -> None:
    """Validate files and print a one-line summary of each."""
    from .config.loader import is_suite, read_yaml

    failed = False
    for path in files:
        try:
            path = _bundled_or_path(path)
            if path.suffix == ".parquet":
                typer.echo(_table_summary(path))
                continue
            if path.suffix.lower() == ".tir":
                typer.echo(_tyre_summary(path))
                continue
            data = read_yaml(path)
            if "type" in data:
                typer.echo(_maneuver_summary(path, data))
            elif is_suite(data):
                typer.echo(_suite_summary(path))
            elif "geometry" in data or "masses" in data:
                typer.echo(_vehicle_summary(path))
            else:
                raise InputError(path, None, "neither a vehicle, a maneuver nor a suite file")
        except InputError as exc:
            typer.echo(_error_lines(exc), err=True)
            failed = True
    if failed:
        raise typer.Exit(code=2)


def _first_comment(text: str) -> str:
    """The first sentence of a YAML file's leading comment block."""
    lines = []
    for line in text.splitlines():
        if not line.startswith("#"):
            break
        lines.append(line.lstrip("# ").strip())
    words = " ".join(lines)
    return words.split(". ")[0].rstrip(".") if words else ""


@app.command(name="list")
def list_bundled(
    kind: Annotated[
        str | None,
        typer.Argument(metavar="[KIND]", help="vehicles, maneuvers, suites or variants (default: all four)."),
    ] = None,
) -> None:
    """List the bundled vehicles, maneuvers, suites and the ESP variants, one line each.

    The names are those `esp run` and `--vehicle` accept."""
    import yaml
    from rich.console import Console
    from rich.table import Table

    from .bundled import bundled_dir
    from .config.loader import is_suite
    from .constants import VARIANT_DESCRIPTIONS

    kinds = ("vehicles", "maneuvers", "suites", "variants")
    if kind is not None and kind not in kinds:
        _fail(InputError("esp list", None, f"unknown kind {kind!r}; known: {', '.join(kinds)}"))
    rows: dict[str, list[tuple[str, str]]] = {k: [] for k in kinds}
    for path in sorted(bundled_dir("vehicles").glob("*.yaml")):
        data = yaml.safe_load(path.read_text()) or {}
        rows["vehicles"].append((path.stem, f"{data.get('name', '')}: {data.get('description', '')}".strip(": ")))
    for path in sorted(bundled_dir("maneuvers").glob("*.yaml")):
        text = path.read_text()
        data = yaml.safe_load(text) or {}
        if is_suite(data):
            rows["suites"].append((path.stem, data.get("description") or _first_comment(text) or data.get("name", "")))
        else:
            rows["maneuvers"].append((path.stem, f"{data.get('name', '')} ({data.get('type', '')})"))
    rows["variants"] = list(VARIANT_DESCRIPTIONS.items())
    shown = kinds if kind is None else (kind,)
    if not sys.stdout.isatty():  # for grep and scripts: one line a name, tab-separated, never wrapped
        try:
            for k in shown:
                for name, text in rows[k]:
                    typer.echo(f"{k}\t{name}\t{text}")
        except BrokenPipeError:  # `esp list | head`
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            raise typer.Exit(code=141) from None
        return
    console = Console(soft_wrap=False)
    for k in shown:
        table = Table(title=k, title_justify="left", show_header=False, box=None, pad_edge=False)
        table.add_column(no_wrap=True, style="bold")
        table.add_column(overflow="fold")
        for name, text in rows[k]:
            table.add_row(name, text)
        console.print(table)


@app.command()
def run(
    target: Annotated[
        str | None,
        typer.Argument(
            metavar="[MANEUVER|SUITE]", help="Maneuver or suite YAML, or a bundled name (default: seed_reproduction)."
        ),
    ] = None,
    vehicle: Annotated[
        str | None, typer.Option(metavar="VEHICLE", help="Vehicle file or bundled name (overrides a suite's).")
    ] = None,
    esp: Annotated[
        list[str] | None,
        typer.Option(
            "--esp",
            metavar="VARIANT[,VARIANT...]",
            help="ESP variant(s), side by side: --esp none,duisburg,redesigned or the option repeated "
            "(overrides a suite's variants).",
        ),
    ] = None,
    store: Annotated[Path, typer.Option(metavar="DIR", help="Results store folder.")] = Path("results"),
    force: Annotated[bool, typer.Option("--force", help="Run again even if the run is in the store.")] = False,
    kpi: Annotated[
        str,
        typer.Option(
            metavar="summary|full", help="What to print: a line per maneuver, vehicle and variant, or every run."
        ),
    ] = "summary",
    characteristics: Annotated[
        bool, typer.Option("--characteristics", help="Instead: print the plant's characteristics for --vehicle.")
    ] = False,
    jobs: Annotated[
        int | None,
        typer.Option(metavar="N", help="Worker processes for a suite (default: all cores; 1: serial).", min=1),
    ] = None,
    durable: Annotated[
        bool,
        typer.Option(
            "--durable", help="fsync every store write, to survive a power cut (slower; sets ESP_STORE_SYNC=1)."
        ),
    ] = False,
    scheduler: Annotated[
        str | None,
        typer.Option(
            metavar="tcp://HOST:PORT",
            help="Run the suite on this Dask scheduler instead; needs the dask extra (pip install '.[dask]').",
        ),
    ] = None,
    esp_params: Annotated[
        Path | None,
        typer.Option(
            "--esp-params",
            metavar="FILE",
            help="An esp: mapping (esp tune's output) over the vehicle's esp section, for every ESP variant.",
        ),
    ] = None,
) -> None:
    """Run a maneuver or a suite into the results store and print a KPI table."""
    from .bundled import resolve_vehicle
    from .suites import resolve_maneuver, run_target

    try:
        if characteristics:
            from .demo import run_demo

            for line in run_demo(resolve_vehicle(vehicle or "bmw_530i_e60")):
                typer.echo(line)
            return
        from .suites.backends import default_jobs

        if durable:
            os.environ["ESP_STORE_SYNC"] = "1"  # read by every write, in the worker processes too

        path = resolve_maneuver(target or "seed_reproduction")
        show = sys.stderr if sys.stderr.isatty() else None  # a progress bar for people, not for logs
        if kpi not in ("summary", "full"):
            raise InputError("--kpi", None, f"{kpi!r} is neither 'summary' nor 'full'")
        width = shutil.get_terminal_size((100, 24)).columns
        overrides = ()
        if esp_params is not None:
            from .tune import esp_params_warnings, read_esp_params

            overrides = read_esp_params(esp_params)
            for warning in esp_params_warnings(path, vehicle, esp, esp_params):
                typer.echo(f"warning: {warning}", err=True)
        for line in run_target(
            path, vehicle, esp, store, force, jobs or default_jobs(), show, scheduler, kpi, width, overrides, esp_params
        ):
            typer.echo(line)
    except KeyboardInterrupt:
        typer.echo("\ninterrupted: the runs written so far are whole; run again to finish the rest", err=True)
        sys.stdout.flush()
        sys.stderr.flush()
        # At once: a compilation interrupted on its thread would hold the interpreter's exit for
        # as long as it runs; the store has nothing half-written (every write is a rename).
        os._exit(130)
    except BrokenPipeError:  # `esp run | head`: the reader left; the runs are stored all the same
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit
        raise typer.Exit(code=141) from None
    except (InputError, OSError) as exc:
        _fail(exc)
    except RuntimeError as exc:  # a characteristic run that diverged: say so, no traceback
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(code=1) from None


@app.command()
def warmup() -> None:
    """Compile the step loop now (the first `esp run` after an install does it too, visibly).

    One loop serves every maneuver and variant; numba keeps it in its on-disk cache beside the
    package, so later runs load it in well under a second."""
    from .suites import plan
    from .suites.command import prepare_step_loop
    from .suites.spec import resolve_maneuver

    try:
        # direct: the same compiled loop as every variant, without a desired-value table to calibrate
        specs = plan(resolve_maneuver("iso3888_1_100kmh"), None, ["direct"])
        stream = sys.stderr if sys.stderr.isatty() else None
        seconds = prepare_step_loop(specs, stream)
    except KeyboardInterrupt:
        typer.echo("\ninterrupted", err=True)
        os._exit(130)
    except (InputError, OSError) as exc:
        _fail(exc)
    typer.echo(f"step loop ready in {seconds:.1f} s")


def _number_list(text: str, option: str) -> list[float]:
    try:
        return [float(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise InputError(option, None, f"{text!r} is not a comma-separated list of numbers") from None


@app.command()
def tune(
    vehicle: Annotated[str, typer.Argument(metavar="VEHICLE", help="Vehicle file or bundled name.")],
    suite: Annotated[str, typer.Option("--suite", metavar="TRAIN", help="Training suite (YAML or bundled name).")],
    validate_suite: Annotated[
        str, typer.Option("--validate", metavar="SUITE", help="Validation suite: its KPIs before and after.")
    ],
    out: Annotated[
        Path | None, typer.Option(metavar="FILE", help="The tuned esp section (default: VEHICLE_tuned_esp.yaml).")
    ] = None,
    spec: Annotated[
        Path | None, typer.Option(metavar="FILE", help="Tuning spec: parameters' bounds, objective weights.")
    ] = None,
    seed: Annotated[int, typer.Option(metavar="N", help="Seed of the search (same seed, same result).")] = 0,
    budget: Annotated[int, typer.Option(metavar="N", help="Most candidates evaluated.", min=5)] = 60,
    jobs: Annotated[
        int | None, typer.Option(metavar="N", help="Worker processes (default: all cores; 1: serial).", min=1)
    ] = None,
    store: Annotated[
        Path | None, typer.Option(metavar="DIR", help="Store of the candidates' runs (default: OUT's name .store).")
    ] = None,
) -> None:
    """Tune the ESP's parameters on a training suite (differential evolution), write them as an
    esp section, and print the validation suite's KPIs before and after."""
    try:
        from .suites.backends import default_jobs
        from .tune import tune as run_tuning

        def say(message: str) -> None:
            if sys.stderr.isatty():
                typer.echo(message, err=True)

        result = run_tuning(
            vehicle, suite, validate_suite, out=out, spec=spec, seed=seed, budget=budget,
            jobs=jobs or default_jobs(), store=store, progress=say,
            warn=lambda message: typer.echo(f"warning: {message}", err=True),
        )  # fmt: skip
        for line in result.lines:
            typer.echo(line)
    except KeyboardInterrupt:
        typer.echo("\ninterrupted: the candidates' runs written so far are whole; no file written", err=True)
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(130)  # as esp run: at once (a compilation's thread would hold the exit)
    except (InputError, OSError) as exc:
        _fail(exc)


@app.command()
def calibrate(
    vehicle: Annotated[str, typer.Argument(metavar="VEHICLE", help="Vehicle file or bundled vehicle name.")],
    out: Annotated[
        Path | None,
        typer.Option(
            metavar="FILE.parquet",
            help="Table file (default: <vehicle>.table.parquet beside the vehicle file; for a bundled "
            "vehicle, in the user's cache folder, never inside the installed package).",
        ),
    ] = None,
    plot: Annotated[bool, typer.Option("--plot", help="Also write PNG plots beside the table.")] = False,
    mu: Annotated[float, typer.Option(metavar="MU", help="Road friction of the sweeps.")] = 1.0,
    speeds: Annotated[str, typer.Option(metavar="KMH,KMH,...", help="Speeds in km/h, comma-separated.")] = ",".join(
        str(v) for v in range(10, 181, 10)
    ),
    swa_max: Annotated[
        float, typer.Option(metavar="DEG", help="Largest steering-wheel angle, deg (at most 720).")
    ] = 720.0,
) -> None:
    """Build the mirrored desired-value tables (yaw rate, side slip, a_y over speed x SWA)."""
    import time

    import numpy as np

    from .bundled import resolve_vehicle
    from .calibration import calibrate as run_calibration
    from .calibration import check_grid, default_swa_grid_deg, plot_table, unsteady_rows

    try:
        vehicle_file = resolve_vehicle(vehicle)
        speed_list = _number_list(speeds, "--speeds")
        grid = default_swa_grid_deg()
        if not 0 < swa_max <= 720:  # NaN too
            raise InputError("--swa-max", None, f"{swa_max:g} deg is outside 0-720 deg")
        grid = np.append(grid[grid < swa_max], swa_max)
        check_grid(speed_list, grid, mu, "--speeds/--swa-max/--mu")
        started = time.perf_counter()
        if sys.stderr.isatty():  # a bar for people, not for logs
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

            with Progress(TextColumn("sweeping speeds"), BarColumn(bar_width=30), MofNCompleteColumn(),
                          TimeElapsedColumn(), transient=True) as bar:  # fmt: skip
                task = bar.add_task("speeds", total=len(speed_list))
                path, table, meta = run_calibration(
                    vehicle_file, out, speed_list, grid, mu, lambda done, _: bar.update(task, completed=done)
                )
        else:
            path, table, meta = run_calibration(vehicle_file, out, speed_list, grid, mu)
        wall = time.perf_counter() - started
        flags = np.bincount(table.flag.ravel(), minlength=3)
        typer.echo(
            f"{path}: {table.speeds.size} speeds x {table.swas.size} angles for {meta['vehicle']} on mu {mu:g} "
            f"in {wall:.1f} s; cells steady {flags[0]}, held (no steady state) {flags[1]}, held (spun) {flags[2]}"
        )
        for line in unsteady_rows(table):  # the table holds the last steady value there: say where
            typer.echo(f"warning: {line}", err=True)
        if plot:
            for png in plot_table(table, meta, path.with_name(path.stem + "_plots")):
                typer.echo(f"wrote {png}")
    except (InputError, OSError) as exc:
        _fail(exc)


@app.command()
def report(
    store: Annotated[Path, typer.Argument(metavar="STORE", help="Results store folder.")],
    out: Annotated[
        Path, typer.Option(metavar="DIR", help="Report folder (index.html, sweep pages, explore.html, figures/).")
    ] = Path("report"),
    maneuver: Annotated[
        list[str] | None, typer.Option(metavar="NAME", help="Only these maneuvers (name or part of it).")
    ] = None,
    vehicle: Annotated[list[str] | None, typer.Option(metavar="NAME", help="Only these vehicles.")] = None,
    variant: Annotated[list[str] | None, typer.Option(metavar="VARIANT", help="Only these variants.")] = None,
    baseline: Annotated[
        str | None,
        typer.Option(metavar="VARIANT", help="The variant every delta is taken against [default: none, if selected]."),
    ] = None,
    jobs: Annotated[
        int, typer.Option(metavar="N", help="Processes rendering figures (default: all cores).", min=0)
    ] = 0,
    explore: Annotated[bool, typer.Option(help="Write the interactive time-series view (explore.html).")] = True,
    explore_extras: Annotated[
        bool,
        typer.Option(
            "--explore-extras", help="Offer every stored signal in explore.html (wheel forces, slips...; ~3x the size)."
        ),
    ] = False,
) -> None:
    """Render the comparison report (HTML and PNG) of a results store; it never re-simulates."""
    from .reporting.build import build_report

    try:
        if sys.stderr.isatty():  # a progress bar for people, not for logs
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

            with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                          transient=True) as bar:  # fmt: skip
                task = bar.add_task("rendering", total=None)

                def progress(done: int, total: int, what: str) -> None:
                    bar.update(task, completed=done, total=total, description=f"rendering {what}")

                index = build_report(
                    store, out, maneuver, vehicle, variant, baseline, jobs or None, progress, explore, explore_extras
                )
        else:
            index = build_report(
                store, out, maneuver, vehicle, variant, baseline, jobs or None, None, explore, explore_extras
            )
        typer.echo(f"wrote {index}")
    except (InputError, OSError) as exc:
        _fail(exc)


def _register_commands() -> None:
    """Commands kept in modules of their own (each imports only typer at load time: start-up stays fast)."""
    from . import cli_data, cli_fmu, cli_replay, cli_schema, cli_store

    cli_data.register(app)
    cli_fmu.register(app)
    cli_replay.register(app)
    cli_schema.register(app)
    cli_store.register(app)


_register_commands()

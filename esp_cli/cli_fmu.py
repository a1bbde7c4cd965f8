"""``esp export-fmu``: the ESP or the vehicle plant as an FMI 2.0 co-simulation FMU.

The logic is in :mod:`esp_cli.fmu` (variables, timing, run-time needs); this module is the command
only and imports nothing but typer at load time (start-up time: no pythonfmu, fmpy or numba).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

HELP = """Export the ESP of a vehicle and variant, or the vehicle plant, as an FMI 2.0 co-simulation FMU.

\b
  esp export-fmu VEHICLE --variant V [--signals ideal|estimated] --out FILE.fmu
  esp export-fmu VEHICLE --plant --out FILE.fmu

The ESP FMU's inputs are the sensor record (ideal) or what the car's sensors give (estimated;
default: the vehicle file's esp.signals), its outputs the four brake-pressure requests, the
engine-torque limit, the yaw moment (direct), the active flag and (estimated) beta_est, mu_est;
the esp: figures are its parameters, the vehicle file's values their start values. It must be
stepped at its sample time (esp.sample_time). The plant FMU's inputs are the actuation record
(steering-wheel angle, pedals, the ESP's requests), its outputs the sensor record, the car's
measured record and the pose; it steps in whole plant steps of 1 ms.

The FMU carries the vehicle file, its tyre files and the desired-value table (redesigned: a car
without one gets one calibrated first, about 10 s with numba's cache warm, written beside its
vehicle file as esp run does), and runs in a Python with esp-cli installed (pythonfmu FMUs call
back into Python). A Python host calls esp_cli.fmu.models.preload() before loading the FMU (for
fmpy's command line: a sitecustomize.py on PYTHONPATH that calls it), or it may abort at exit;
on Linux a non-Python host needs LD_PRELOAD=libpython3.X.so. A refused request (a step that is
not the sample time, a parameter value the vehicle schema refuses) ends the simulation: doStep
returns fmi2Discard, and the reason is logged (category logStatusError), so turn the FMU's
logging on to read it (fmpy: debug_logging=True). Building needs pythonfmu:
pip install 'esp-cli[fmu]'.
Exit codes: 0 written, 2 bad input."""


def register(app: typer.Typer) -> None:
    """Add the ``export-fmu`` command to ``app``."""

    @app.command(name="export-fmu", help=HELP)
    def export_fmu(
        vehicle: Annotated[str, typer.Argument(help="Vehicle file or bundled vehicle name.")],
        out: Annotated[Path, typer.Option(help="The FMU file to write (.fmu).")],
        variant: Annotated[
            str | None, typer.Option(help="ESP variant: direct, duisburg, improved or redesigned.")
        ] = None,
        signals: Annotated[
            str | None, typer.Option(help="What the ESP reads: ideal or estimated (default: the vehicle file's).")
        ] = None,
        plant: Annotated[bool, typer.Option("--plant", help="Export the vehicle plant instead of the ESP.")] = False,
    ) -> None:
        from .cli import _fail
        from .errors import InputError, require_text_path

        try:
            require_text_path(Path.cwd(), "the working folder")  # the FMU's build and validation resolve it
            if plant and (variant is not None or signals is not None):
                option = "--variant" if variant is not None else "--signals"
                reason = "a plant FMU has no ESP: leave it out, or export the ESP without --plant"
                raise InputError(None, option, reason)
            if not plant and variant is None:
                reason = "give --variant V to export the ESP, or --plant to export the vehicle plant"
                raise InputError(None, None, reason)
            from .fmu.export import export_esp, export_plant

            if plant:
                path, config = export_plant(vehicle, out)
            else:
                path, config = export_esp(vehicle, variant, out, signals, say=lambda line: typer.echo(line, err=True))
        except (InputError, OSError) as exc:
            _fail(exc)
            return
        kinds = [v["causality"] for v in config["variables"]]
        typer.echo(
            f"wrote {path}: {config['description']}; {kinds.count('input')} inputs, {kinds.count('output')} outputs, "
            f"{kinds.count('parameter')} parameters. It runs in a Python with esp-cli installed."
        )

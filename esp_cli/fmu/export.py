"""Build the FMUs (``esp export-fmu``): check the request, stage the FMU's resources, call pythonfmu.

What an FMU carries in ``resources/`` (so that it runs from any folder, without the vehicle file or
the project where it was exported):

* ``EspController.py`` / ``EspPlant.py``: the model class, a subclass of
  :class:`esp_cli.fmu.slave.EspSlave` / :class:`~esp_cli.fmu.slave.PlantSlave`;
* ``esp_fmu.json``: what was exported (vehicle, variant, signals, esp version), the variables with
  their units and start values, and the records' layout the installed package must match;
* ``vehicle/``: the vehicle file byte for byte, its tyre property files at the relative paths it
  names, and (``redesigned``) its desired-value table, so the table's vehicle hash still matches;
* ``requirements.txt``: ``esp-cli`` at the exporting version (``pythonfmu deploy`` installs it);
* ``pythonfmu/``: pythonfmu's Python runtime (pythonfmu copies it in).

Building needs ``pythonfmu`` (the ``fmu`` extra); its wheel ships the prebuilt FMI wrapper
libraries for linux64 and win64, so no compiler is involved. With ``fmpy`` installed the result is
checked with fmpy's model-description validation before it is moved to ``out``.
"""

from __future__ import annotations

import importlib
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path, PurePosixPath

from .. import __version__
from ..constants import PLANT_STEP_S, VARIANTS
from ..errors import InputError
from .layout import esp_vars, layout, plant_vars
from .slave import CONFIG_FILE, VEHICLE_DIR

SIGNALS = ("ideal", "estimated")
MODEL_NAMES = {"esp": "EspController", "plant": "EspPlant"}
_SCRIPT = '''"""{what}: an FMI 2.0 co-simulation model written by `esp export-fmu` (esp {version}).

It runs in a Python with esp-cli {version} installed (pip install esp-cli); see esp_cli.fmu.
"""

import ctypes

# pythonfmu's loader finds the model class by the text "class <name>(Fmi2Slave):"
from esp_cli.fmu.slave import {base} as Fmi2Slave  # noqa: N814

# pythonfmu 0.7's wrapper (findClass in PySlaveInstance.cpp) runs this file again at every
# instantiation, this module's namespace as its globals, and then releases that namespace, a
# reference it only borrowed (PyModule_GetDict). Take one for it each time the file runs: measured,
# the namespace's count stays at 2 over three instances (the import's run keeps one for the
# process); without it the count is 0 after the first instance and the second one crashes.
ctypes.pythonapi.Py_IncRef(ctypes.py_object(globals()))


class {name}(Fmi2Slave):
    """{what}."""
'''


def _needs_pythonfmu():
    try:
        from pythonfmu import FmuBuilder
    except ImportError:
        raise InputError(
            None, None, "building an FMU needs pythonfmu: pip install 'esp-cli[fmu]' (or pip install pythonfmu fmpy)"
        ) from None
    return FmuBuilder


def _check_out(out: Path) -> Path:
    out = Path(out)
    if out.suffix.lower() != ".fmu":
        raise InputError(out, None, "an FMU's file name ends in .fmu")
    if out.is_dir():
        raise InputError(out, None, "is a folder: give the FMU's file name, e.g. --out esp.fmu")
    folder = out.absolute().parent
    if not folder.is_dir():
        what = "is not a folder" if folder.exists() else "does not exist"
        raise InputError(out, None, f"cannot write: {folder} {what}")
    if out.exists() and not os.access(out, os.W_OK):
        raise InputError(out, None, "cannot write: permission denied")
    probe = _temporary(out)
    try:  # before the build: a folder that takes no file fails now, under the name given
        probe.open("xb").close()
    except OSError as exc:
        raise InputError(out, None, f"cannot write into {folder}: {exc.strerror or exc}") from None
    probe.unlink(missing_ok=True)
    return out


def _temporary(out: Path) -> Path:
    """The file an FMU is written to before it is renamed to ``out`` (same folder: an atomic rename)."""
    return out.absolute().parent / f".{out.name}.tmp-{os.getpid()}"


def _stage_vehicle(vehicle_file: Path, vehicle, folder: Path) -> None:
    """Copy the vehicle file and its tyre files (at the relative paths it names) into ``folder``."""
    from ..config.vehicle import tyre_path

    folder.mkdir(parents=True)
    shutil.copyfile(vehicle_file, folder / vehicle_file.name)
    for axle in ("front", "rear"):
        tyre = getattr(vehicle.tyres, axle)
        relative = PurePosixPath(tyre.file.replace("\\", "/"))
        if relative.is_absolute() or ".." in relative.parts:
            raise InputError(
                vehicle_file,
                f"tyres.{axle}.file",
                f"{tyre.file!r}: an FMU carries the tyre file beside the vehicle file, so it must be named by a path "
                "inside the vehicle file's folder (relative, without '..'); copy it there",
            )
        target = folder / relative
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(tyre_path(vehicle_file, tyre), target)


def _build(kind: str, config: dict, stage: Path, out: Path, **options) -> Path:
    """pythonfmu's build of the staged resources into a temporary file, validated, then moved to ``out``."""
    builder = _needs_pythonfmu()
    name = MODEL_NAMES[kind]
    base = "EspSlave" if kind == "esp" else "PlantSlave"
    script = stage / "model" / f"{name}.py"
    script.parent.mkdir()
    script.write_text(_SCRIPT.format(what=config["description"], version=__version__, base=base, name=name))
    (stage / CONFIG_FILE).write_text(json.dumps(config, indent=1), encoding="utf-8")
    (stage / "requirements.txt").write_text(f"esp-cli=={__version__}\n")
    built = stage / f"{name}.fmu"
    path_before = list(sys.path)
    importlib.invalidate_caches()  # pythonfmu imports the script by name from a folder new to the finders
    try:
        builder.build_FMU(
            script,
            dest=built,
            project_files=[stage / VEHICLE_DIR, stage / CONFIG_FILE, stage / "requirements.txt"],
            **options,
        )
    finally:  # pythonfmu puts the script's folder on sys.path and imports it as a module
        sys.path[:] = path_before
        sys.modules.pop(name, None)
    _validate(built)
    tmp = _temporary(out)
    try:
        shutil.copyfile(built, tmp)
        os.replace(tmp, out)
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror, str(out)) from None
    finally:
        tmp.unlink(missing_ok=True)
    return out


def _validate(fmu: Path) -> None:
    """fmpy's checks of the model description (when fmpy is installed): a problem is a bug here."""
    try:
        from fmpy.validation import validate_fmu
    except ImportError:
        return
    problems = validate_fmu(str(fmu))
    if problems:
        raise RuntimeError(f"the FMU built fails fmpy's validation: {'; '.join(problems)}")


def _vehicle(name: str):
    from ..bundled import resolve_vehicle
    from ..vehicle.model import load_vehicle

    path = resolve_vehicle(name)
    vehicle, plant = load_vehicle(path)
    return Path(path), vehicle, plant


# estimate: a BMW redesigned export that calibrated took 11 s on the 2-core dev machine (issue 18's
# review), numba's cache warm; a first run compiles the calibration's functions too (minutes)
CALIBRATE_S = 11.0


def export_esp(vehicle_name: str, variant: str, out: Path, signals: str | None = None, say=None) -> tuple[Path, dict]:
    """The ESP of ``variant`` for a vehicle (a path or a bundled name) as an FMU at ``out``.
    ``signals`` default to the vehicle file's ``esp.signals``. ``redesigned`` without the vehicle's
    desired-value table calibrates one first and writes it beside the vehicle file (as ``esp run``
    does), telling ``say`` (a callable taking a line, e.g. ``print``) before. Returns (path, the
    export record)."""
    known = ", ".join(v for v in VARIANTS if v != "none")
    if variant == "none":
        raise InputError(None, "--variant", f"'none' has no controller to export ({known}); for the car use --plant")
    if variant not in VARIANTS:
        raise InputError(None, "--variant", f"unknown variant {variant!r}; known: {known}")
    if signals is not None and signals not in SIGNALS:
        raise InputError(None, "--signals", f"unknown signals {signals!r}; known: {', '.join(SIGNALS)}")
    out = _check_out(out)
    vehicle_file, vehicle, plant = _vehicle(vehicle_name)
    signals = signals or vehicle.esp.signals
    from ..esp.params import EspParamError
    from ..esp.params import build_controller as build_esp
    from ..suites.execute import car_data_of

    esp = vehicle.esp.model_copy(update={"signals": signals})
    table_path = None
    table = None
    if variant == "redesigned":
        from ..calibration import ensure_table, table_file

        table_path = table_file(vehicle_file, vehicle)
        if not table_path.exists() and say is not None:
            say(
                f"no desired-value table for {vehicle.name}: calibrating one (about {CALIBRATE_S:.0f} s, "
                "longer while numba first compiles), "
                f"written to {table_path}"
            )
        table = ensure_table(vehicle_file, vehicle)  # calibrated first if missing, as `esp run` does
    car = car_data_of(vehicle, plant)
    try:
        built = build_esp(car, esp, variant, PLANT_STEP_S, table)
    except EspParamError as exc:
        raise InputError(vehicle_file, exc.field, exc.reason) from None
    ts = built.params.sample_time
    description = (
        f"ESP of {vehicle.name}, variant {variant}, {signals} signals, sample time {ts * 1e3:g} ms (esp {__version__})"
    )
    config = {
        "kind": "esp",
        "esp_version": __version__,
        "description": description,
        "vehicle": vehicle.name,
        "vehicle_file": vehicle_file.name,
        "table_file": None if table_path is None else table_path.name,
        "variant": variant,
        "signals": signals,
        "layout": layout(),
        "variables": [v.to_json() for v in esp_vars(esp, variant, signals, car.characteristic_speed)],
    }
    with tempfile.TemporaryDirectory(prefix="esp_fmu_") as tmp:
        stage = Path(tmp)
        _stage_vehicle(vehicle_file, vehicle, stage / VEHICLE_DIR)
        if table_path is not None:
            shutil.copyfile(table_path, stage / VEHICLE_DIR / table_path.name)
        path = _build("esp", config, stage, out, canHandleVariableCommunicationStepSize=False)
    return path, config


def export_plant(vehicle_name: str, out: Path) -> tuple[Path, dict]:
    """The vehicle plant (ABS, powertrain, sensors) of a vehicle as an FMU at ``out``."""
    out = _check_out(out)
    vehicle_file, vehicle, _ = _vehicle(vehicle_name)
    description = f"vehicle plant of {vehicle.name} with its ABS, powertrain and sensors (esp {__version__})"
    config = {
        "kind": "plant",
        "esp_version": __version__,
        "description": description,
        "vehicle": vehicle.name,
        "vehicle_file": vehicle_file.name,
        "layout": layout(),
        "variables": [v.to_json() for v in plant_vars(vehicle.esp.sample_time)],
    }
    with tempfile.TemporaryDirectory(prefix="esp_fmu_") as tmp:
        stage = Path(tmp)
        _stage_vehicle(vehicle_file, vehicle, stage / VEHICLE_DIR)
        path = _build("plant", config, stage, out)
    return path, config

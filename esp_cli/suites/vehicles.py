"""The cars of a specification: the plant it simulates (a Monte Carlo sample's car), the nominal
car its ESP is calibrated on, and their content fingerprints for the run id.

Loading is cached by file, modification time and overrides, so a suite loads each vehicle file
once per process however many specifications use it. Planning, fingerprints and checks read the
car's data only (:func:`vehicle_data_for`, numba not loaded); a run takes its compiled plant
(:func:`vehicle_for`).
"""

from __future__ import annotations

import hashlib
from functools import lru_cache
from pathlib import Path

from ..config.vehicle import tyre_path
from ..errors import InputError
from ..jit import interpreted
from ..vehicle.model import build_plant, check_plant, load_vehicle, read_vehicle
from . import sampling


def file_digest(path: Path) -> str:
    """sha256 of a file, read again only when its size or modification time changes."""
    st = Path(path).stat()
    return _digest(str(Path(path).resolve()), st.st_mtime_ns, st.st_size)


@lru_cache(maxsize=256)
def _digest(path: str, mtime_ns: int, size: int) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def vehicle_data_for(vehicle_file: Path, overrides: tuple = ()):
    """The vehicle of a vehicle file with ((dotted path, SI value), ...) set, validated as
    :func:`vehicle_for` validates it (a Monte Carlo sample's plant checked too) without loading
    numba; the same vehicle object :func:`vehicle_for` gives."""
    if not overrides:
        return read_vehicle(vehicle_file)[0]
    file = Path(vehicle_file).resolve()
    return _sampled_data(str(file), file.stat().st_mtime, overrides)


def vehicle_for(vehicle_file: Path, overrides: tuple = ()):
    """(vehicle, plant) of a vehicle file with ((dotted path, SI value), ...) set: the plant compiled."""
    if not overrides:
        return load_vehicle(vehicle_file)
    file = Path(vehicle_file).resolve()
    return _sampled_vehicle(str(file), file.stat().st_mtime, overrides)


def _sampled_plant(file: str, vehicle, overrides: tuple):
    try:
        plant = build_plant(vehicle, Path(file))
        check_plant(plant, Path(file))
    except (ArithmeticError, InputError) as exc:
        values = ", ".join(f"{path} = {value:.6g}" for path, value in overrides)
        raise InputError(file, getattr(exc, "field", None), f"with the Monte Carlo sample {values}: {exc}") from None
    return plant


@lru_cache(maxsize=64)
def _sampled_data(file: str, mtime: float, overrides: tuple):
    nominal, _ = read_vehicle(file)
    vehicle, _ = sampling.apply(nominal, [(path, "absolute", value) for path, value in overrides])
    with interpreted():  # the sample's plant checked, not kept
        _sampled_plant(file, vehicle, overrides)
    return vehicle


@lru_cache(maxsize=64)
def _sampled_vehicle(file: str, mtime: float, overrides: tuple):
    vehicle = _sampled_data(file, mtime, overrides)
    return vehicle, _sampled_plant(file, vehicle, overrides)


def controller_vehicle(vehicle_file: Path, overrides: tuple = ()):
    """(vehicle, plant) the ESP is built from: the nominal car (a control unit is calibrated on
    it, not on the sampled one), with the sampled car's esp section (its own parameters)."""
    nominal, plant = load_vehicle(vehicle_file)
    if not overrides:
        return nominal, plant
    return nominal.model_copy(update={"esp": vehicle_for(vehicle_file, overrides)[0].esp}), plant


def fingerprint(vehicle_file: Path, overrides: tuple = ()) -> dict:
    """The vehicle's resolved data and its tyre files' digests: what a run's result depends on."""
    vehicle = vehicle_data_for(vehicle_file, overrides)
    return {
        "vehicle": vehicle.model_dump(mode="json"),
        "tyres": {
            axle: file_digest(tyre_path(vehicle_file, getattr(vehicle.tyres, axle))) for axle in ("front", "rear")
        },
    }


def without_esp(print_: dict) -> dict:
    """A run without ESP does not depend on the vehicle's esp section, nor on the sensors it reads."""
    vehicle = {k: v for k, v in print_["vehicle"].items() if k not in ("esp", "sensors")}
    return {**print_, "vehicle": vehicle}


def esp_section(esp, overrides: tuple):
    """The vehicle file's ``esp`` section with a suite's overrides: top-level fields set as given
    (the named grids, a ``grid:`` path such as ``esp.k_r``; the plan validates them), dotted ones
    below it (``estimator.mu_default``) set and validated by the schema; ``weights`` as a tuple of
    (speed, beta_tol, r_tol, torque_budget) nodes in SI (a tuning's schedule, :mod:`esp_cli.tune`)."""
    named = {k: v for k, v in overrides if "." not in k}
    if isinstance(named.get("weights"), tuple):  # esp tune's schedule: ((speed, beta_tol, r_tol, torque_budget), ...)
        from ..config.vehicle import WeightNode

        keys = ("speed", "beta_tol", "r_tol", "torque_budget")
        named["weights"] = [WeightNode(**dict(zip(keys, node, strict=True))) for node in named["weights"]]
    paths = [(k, "absolute", float(v)) for k, v in overrides if "." in k]
    e = esp.model_copy(update=named)
    return sampling.apply(e, paths)[0] if paths else e

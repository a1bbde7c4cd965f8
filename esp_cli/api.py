"""The Python API: what the command line does, as functions returning plain data.

=========================================  =====================================================
function                                   returns
=========================================  =====================================================
``run(target, vehicle=, variant=, ...)``   the runs rows of that maneuver or suite (DataFrame),
                                           simulated into ``store`` (or found there)
``calibrate(vehicle, out=, ...)``          :class:`Calibration`: the table's path, the table
                                           (speeds m/s, SWA rad, yaw rate, side slip, a_y, flags)
                                           and its metadata
``read_store(store)``                      :class:`Results`: the runs rows, and the timeseries of
                                           any runs on demand
``report(store, out=, ...)``               the path of the report's ``index.html``
``tune(vehicle, suite=, validate=, ...)``  a dict: the tuned file's path, the parameters (SI)
                                           before and after, the objective on the training suite
                                           before and after with its terms, the validation
                                           suite's KPIs before and after (:mod:`esp_cli.tune`)
=========================================  =====================================================

Bad input raises :class:`esp_cli.errors.InputError` (the CLI prints it and exits 2). The CLI is a
thin layer over these functions.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from . import store as _store
from .bundled import resolve_vehicle
from .errors import require_text_path


@dataclass(frozen=True)
class Calibration:
    path: Path
    table: object  # esp_cli.desired_table.Table
    metadata: dict


@dataclass(frozen=True)
class Results:
    """A results store: its runs rows, and each run's timeseries when asked for."""

    folder: Path
    runs: pd.DataFrame

    def timeseries(self, run_ids: str | Iterable[str] | None = None) -> pd.DataFrame:
        """The timeseries of ``run_ids`` (all runs when None); SI units, angles in rad."""
        return _store.read_timeseries(self.folder, run_ids)


def run(
    target: str | Path = "seed_reproduction",
    *,
    vehicle: str | None = None,
    variant: str | Sequence[str] | None = None,
    store: str | Path = "results",
    force: bool = False,
    jobs: int = 1,
    esp_params: str | Path | None = None,
) -> pd.DataFrame:
    """Run a maneuver or suite (a path, or a bundled name such as ``"iso3888_1_100kmh"``) into
    ``store``; returns its runs rows in plan order (runs already stored are read, not re-run,
    unless ``force``). ``vehicle`` and ``variant`` override the file's (a maneuver file runs on
    the BMW without ESP by default); ``variant`` may name several, ``["none", "redesigned"]`` or
    ``"none,redesigned"``, run side by side. ``esp_params`` (a file of ``esp tune``'s, or any
    ``esp:`` mapping) sets those esp-section fields of every ESP run (:func:`esp_cli.tune.read_esp_params`)."""
    from .suites.command import run_suite
    from .suites.spec import resolve_maneuver

    path = resolve_maneuver(str(target))
    variants = None if variant is None else [variant] if isinstance(variant, str) else list(variant)
    overrides, where = (), None
    if esp_params is not None:
        from .tune import read_esp_params

        overrides, where = read_esp_params(Path(esp_params)), Path(esp_params)
    pairs = run_suite(path, vehicle, variants, Path(store), force, jobs, None, None, overrides, where)
    return pd.DataFrame([row for row, _ in pairs])


def calibrate(
    vehicle: str | Path,
    *,
    out: str | Path | None = None,
    speeds_kmh: Sequence[float] | None = None,
    swa_deg: Sequence[float] | None = None,
    mu: float = 1.0,
) -> Calibration:
    """Build the desired-value table of a vehicle (a path or a bundled name): semi-steady-state
    cornering sweeps, mirrored (``esp calibrate``). Written to ``out``, or beside the vehicle."""
    from . import calibration as _calibrate

    speeds = _calibrate.DEFAULT_SPEEDS_KMH if speeds_kmh is None else speeds_kmh
    path, table, metadata = _calibrate.calibrate(resolve_vehicle(str(vehicle)), out, speeds, swa_deg, mu)
    return Calibration(path, table, metadata)


def read_store(store: str | Path = "results") -> Results:
    """The runs rows of a results store (InputError when it is none or holds no runs)."""
    require_text_path(os.path.realpath(store))  # pyarrow opens UTF-8 paths only (realpath: no raise on a link loop)
    return Results(Path(store), _store.read_runs(store))


def report(
    store: str | Path = "results",
    out: str | Path = "report",
    *,
    baseline: str | None = None,
    maneuvers: list[str] | None = None,
    vehicles: list[str] | None = None,
    variants: list[str] | None = None,
    explore: bool = True,
) -> Path:
    """Render the comparison report of ``store`` into ``out``; returns the path of index.html."""
    from .reporting.build import build_report

    return build_report(Path(store), Path(out), maneuvers, vehicles, variants, baseline, explore=explore)


def tune(
    vehicle: str | Path,
    *,
    suite: str | Path,
    validate: str | Path,
    out: str | Path | None = None,
    spec: str | Path | None = None,
    seed: int = 0,
    budget: int = 60,
    jobs: int = 1,
    store: str | Path | None = None,
) -> dict:
    """Tune the vehicle's esp section on the training ``suite`` (``esp tune``, :mod:`esp_cli.tune`):
    writes ``out`` (default ``<vehicle>_tuned_esp.yaml`` here) and returns plain data: ``out``,
    ``store``, ``params`` (name -> (before, after), SI), ``objective`` (before, after),
    ``terms_before``/``terms_after``, ``validation_before``/``validation_after`` ({"maneuver |
    variant": KPIs}), ``validation_objective`` (before, after), ``evaluations``, ``seconds``."""
    from .tune import tune as _tune

    t = _tune(vehicle, suite, validate, out=out, spec=spec, seed=seed, budget=budget, jobs=jobs, store=store)
    return {
        "out": t.out,
        "store": t.store,
        "params": t.params,
        "objective": (t.objective_before, t.objective_after),
        "terms_before": t.terms_before,
        "terms_after": t.terms_after,
        "validation_before": {f"{m} | {v}": kpis for (m, v), kpis in t.validation_before.items()},
        "validation_after": {f"{m} | {v}": kpis for (m, v), kpis in t.validation_after.items()},
        "validation_objective": t.validation_objective,
        "evaluations": t.evaluations,
        "seconds": t.seconds,
    }

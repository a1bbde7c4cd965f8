"""The registry of maneuver types: each type is one module of :mod:`esp_cli.maneuvers.types`
(or a module of the user's) that builds what drives the plant, orchestrates its runs (a series
such as the sine with dwell after its slowly increasing steer), computes its metrics and names
its KPI columns. The runner, the store's rows and the terminal's KPI table ask the registry;
adding a type is adding a file that calls :func:`register` (the built-in modules are found by
walking the package, so a new file there needs no edit elsewhere).

A type is a :class:`ManeuverType`:

===================  ======================================================================
member               what it is
===================  ======================================================================
``names``            the maneuver-file ``type`` values it handles
``kpi_columns``      per name, the runs-row metrics its KPI tables show, in order
``comparison``       how the report compares variants on it: ``lane_change`` (stable inside
                     the course, cone lines), ``sine_with_dwell`` (per series, FMVSS 126
                     margins) or ``other`` (not spun, |β|, pressure)
``execute(ctx)``     all runs of one specification, through ``ctx.single(setup, details,
                     compute)`` (:class:`esp_cli.suites.execute.Context`), in order;
                     ``compute(ts, status)`` gets the timeseries frame (or, with
                     ``frame=False``, its read-only columns, which ``esp_cli.metrics`` reads
                     alike: no frame is built)
``extent(spec, v)``  optional: (x range, y range) in m the road's patches must touch, for the
                     specification and its vehicle (and the type's own checks of them)
``metric_columns``   the type's own runs-row metrics beyond the store's: name -> ``float64``,
                     ``int64`` or ``bool`` (registered with the store)
``labels``           their human names and units for tables: name -> (label, unit)
``role``             ``main``, or ``helper`` for runs a series makes on the way (the SIS that
                     finds A): the report groups helpers with the series, not as its subject
``expected_runs``    optional: (RunSpec) -> how many runs the specification will make, for
                     the progress bar (default: one per direction the maneuver names)
===================  ======================================================================
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable
from dataclasses import dataclass, field

from ..config import maneuver as maneuver_schema
from ..errors import InputError
from ..kpi import LABELS


@dataclass(frozen=True)
class ManeuverType:
    names: tuple[str, ...]
    execute: Callable  # (Context) -> list[RunResult]
    kpi_columns: dict[str, tuple[str, ...]] = field(default_factory=dict)
    comparison: str = "other"
    extent: Callable | None = None  # (RunSpec, Vehicle) -> ((x0, x1), (y0, y1)) or None
    metric_columns: dict[str, str] = field(default_factory=dict)
    labels: dict[str, tuple[str, str]] = field(default_factory=dict)
    role: str = "main"
    expected_runs: Callable | None = None  # (RunSpec) -> int, an estimate for the progress bar


_TYPES: dict[str, ManeuverType] = {}
_LOADED = False


def register(kind: ManeuverType) -> ManeuverType:
    """Add a maneuver type (a later registration of a name replaces the earlier one); its names
    become valid ``type`` values of maneuver files."""
    if kind.role not in ("main", "helper"):
        raise ValueError(f"maneuver type {kind.names}: role {kind.role!r} is not 'main' or 'helper'")
    if kind.metric_columns:  # the store (pyarrow) loads only for a type with columns of its own
        from .. import store

        store.register_metric_columns(kind.metric_columns)
    LABELS.update(kind.labels)
    for name in kind.names:
        _TYPES[name] = kind
        maneuver_schema.register_type_name(name)
    return kind


def _load_built_ins() -> None:
    global _LOADED
    if _LOADED:
        return
    _LOADED = True
    from . import types

    for info in pkgutil.iter_modules(types.__path__):
        importlib.import_module(f"{types.__name__}.{info.name}")


def get(name: str) -> ManeuverType:
    """The type registered for ``name``; KeyError naming the known ones."""
    _load_built_ins()
    try:
        return _TYPES[name]
    except KeyError:
        # a type registered in the user's code but not in this process (a spawned or Dask worker)
        raise InputError(
            None,
            "type",
            f"no maneuver type {name!r} in this process; known: {', '.join(sorted(_TYPES))} "
            "(a type registered in your own code must be importable by the workers too)",
        ) from None


def names() -> list[str]:
    _load_built_ins()
    return sorted(_TYPES)


def kpi_columns(name: str) -> tuple[str, ...]:
    """The KPI columns of a type name (empty for an unknown one)."""
    _load_built_ins()
    kind = _TYPES.get(name)
    return kind.kpi_columns.get(name, ()) if kind else ()


def expected_runs(spec) -> int:
    """How many runs ``spec`` will make (the type's estimate; else one per direction it names)."""
    _load_built_ins()
    kind = _TYPES.get(spec.maneuver.type)
    if kind is not None and kind.expected_runs is not None:
        return max(1, int(kind.expected_runs(spec)))
    direction = getattr(spec.maneuver, "direction", None)
    return 2 if direction == "both" else 1

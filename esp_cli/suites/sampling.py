"""Monte Carlo sampling of a suite (DESIGN §6; the schema is :mod:`esp_cli.config.suite`).

One ``numpy.random.default_rng(seed)`` draws ``samples`` values for each parameter in the order
listed (column by column), so appending a parameter leaves the earlier columns' draws unchanged.
:func:`apply` sets a sample's values on a vehicle or a maneuver and validates it again.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pydantic import BaseModel

from ..config.suite import MonteCarlo
from ..config.units import parse_quantity


def draw(mc: MonteCarlo) -> np.ndarray:
    """The (samples, parameters) matrix of draws: values in SI, or factors."""
    rng = np.random.default_rng(mc.seed)
    columns = []
    for d in mc.parameters:
        unit = d.unit
        if d.distribution == "uniform":
            columns.append(rng.uniform(parse_quantity(d.low, unit), parse_quantity(d.high, unit), mc.samples))
        else:
            values = rng.normal(parse_quantity(d.mean, unit), parse_quantity(d.std, unit), mc.samples)
            if d.clip is not None:
                values = np.clip(values, parse_quantity(d.clip[0], unit), parse_quantity(d.clip[1], unit))
            columns.append(values)
    return np.column_stack(columns)


def _get(obj: Any, path: list[str]) -> Any:
    for name in path:
        if obj is None:
            return None
        obj = getattr(obj, name)
    return obj


def _set(data: dict, path: list[str], value: float) -> None:
    for name in path[:-1]:
        data = data[name]
    data[path[-1]] = value


def apply(obj: BaseModel, assignments: list[tuple[str, str, float]]) -> tuple[BaseModel, dict[str, float]]:
    """``obj`` with each (parameter path below the root, mode, draw) applied, validated again
    by its schema; returns it and the values set. A path whose section ``obj`` does not have
    is left out. Raises pydantic's ValidationError for a value the schema refuses."""
    data = None
    applied: dict[str, float] = {}
    for path_text, mode, value in assignments:
        path = path_text.split(".")
        if _get(obj, path[:-1]) is None:
            continue  # this maneuver has no such section
        nominal = _get(obj, path)
        if mode == "factor":
            if nominal is None:
                continue
            value = float(nominal) * value
        data = data if data is not None else obj.model_dump()
        _set(data, path, float(value))
        applied[path_text] = float(value)
    if data is None:
        return obj, applied
    return type(obj).model_validate(data), applied

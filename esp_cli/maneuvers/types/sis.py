"""Slowly increasing steer (FMVSS 126 S7.6, STANDARDS.md §1): a steering-wheel ramp at a held
speed (13.5 deg/s from 1 s, up to 270 deg), stopped when |a_y| reaches ``ay_stop``; A is the
steering-wheel angle of 0.3 g from a linear fit (:func:`esp_cli.metrics.sis_a`), averaged over the
directions run. The sine with dwell and the fishhook use it to scale their amplitudes; both run
the SIS first through :func:`sis_a`.
"""

from __future__ import annotations

import math
from dataclasses import replace

from ...config.maneuver import SIS_MAX_ANGLE_RAD
from ...constants import PLANT_STEP_S
from ...errors import InputError
from ..registry import ManeuverType, register

# The simulation side (numpy, the metrics, the plant) loads when a run is set up: ``esp check`` and
# planning load this module for its names and checks only.

NO_A = "not run: the slowly increasing steer found no A (a_y never reached 0.3 g)"
KPI_COLUMNS = {"sis": ("sis_a_deg", "max_abs_ay_mps2")}


def setup(m, plant, keys, direction: float):
    """Slowly increasing steer at a held speed, ramp from 1 s, up to 270 deg."""
    import numpy as np

    from .. import signals
    from ..setup import base

    m = m.model_copy(update={"speed": keys.speed})
    start = 1.0
    duration = start + SIS_MAX_ANGLE_RAD / keys.rate + 0.5  # run_durations bounds it
    run = base(plant, m, duration)
    t = np.arange(run.actuation.shape[0]) * PLANT_STEP_S
    from ...vehicle import signals as s

    run.actuation[:, s.SWA] = signals.sis_ramp(t, keys.rate, start, SIS_MAX_ANGLE_RAD, direction)
    run.stop_ay = keys.ay_stop
    return run


def sis_runs(ctx, keys):
    """The SIS runs of ``keys`` (a sis maneuver's or a series' ``sis`` section); returns
    [(RunResult, A in rad)]."""
    from ... import metrics
    from ..setup import directions

    out = []
    spec = ctx.spec
    sis_ctx = replace(
        ctx, spec=replace(spec, maneuver=spec.maneuver.model_copy(update={"type": "sis", "speed": keys.speed}))
    )
    for direction in directions(keys.direction):
        run = setup(sis_ctx.maneuver, ctx.plant, keys, direction)
        found: list[float] = []

        def compute(ts, status, found=found):
            a = metrics.sis_a(ts)
            found.append(a)
            return {"sis_a_deg": math.degrees(a)}

        details = {
            "series": f"{spec.maneuver.name}: SIS",
            "direction": "left" if direction > 0 else "right",
            "sis": keys.model_dump(mode="json"),
        }
        result = sis_ctx.single(run, details, compute, frame=False)
        a = found[0] if found else math.radians(result.row.get("sis_a_deg") or float("nan"))
        out.append((result, a))
    return out


def sis_a(ctx, keys=None):
    """(A in rad, the SIS runs); A is None when no run reached 0.3 g (a low-mu road, a spin):
    the SIS runs are then stored with that verdict and the amplitudes built on A are not run,
    and the suite goes on."""
    import numpy as np

    from ... import store

    keys = keys or ctx.maneuver.sis
    runs = sis_runs(ctx, keys)
    values = [a for _, a in runs if math.isfinite(a)]
    if not values:
        for result, _ in runs:
            if result.row.get("series_verdict") != NO_A:
                result.row["series_verdict"] = NO_A
                if ctx.store_dir is not None:  # stored (now or before): the verdict is a row change only
                    store.rewrite_row(ctx.store_dir, result.row)
        return None, [r for r, _ in runs]
    return float(np.mean(np.abs(values))), [r for r, _ in runs]


def resolve_amplitude(rule, a_sis: float | None, where, field_name) -> float:
    """A steering-wheel amplitude (rad) from a rule: ('rad', angle) or ('A', multiple of A)."""
    kind, value = rule
    if kind == "rad":
        return value
    if a_sis is None:
        raise InputError(where, field_name, "an amplitude in multiples of A needs the SIS result")
    return value * a_sis


def execute(ctx):
    m = ctx.maneuver
    keys = m.sis.model_copy(
        update={"rate": m.rate or m.sis.rate, "ay_stop": m.ay_stop, "direction": m.direction, "speed": m.speed}
    )
    return [result for result, _ in sis_runs(ctx, keys)]


register(ManeuverType(("sis",), execute, KPI_COLUMNS, role="helper"))

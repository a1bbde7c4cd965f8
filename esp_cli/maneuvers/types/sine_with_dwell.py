"""FMVSS 126 / UN R140 sine with dwell (STANDARDS.md §1): the slowly increasing steer finds A,
then a 0.7 Hz sine with a 500 ms dwell at each amplitude (1.5A in steps of 0.5A up to
max(6.5A, 270 deg), capped at 300 deg, or the file's own list), each direction a series.

Metrics per run: peak yaw rate, the yaw-rate ratios at COS + 1.00 s and + 1.75 s, the lateral
displacement at BOS + 1.07 s, pass; the series' verdict (:func:`~esp_cli.metrics.swd_series_verdict`:
pass, fail, or not judged when every run failed or diverged) on every row of it.
"""

from __future__ import annotations

import functools

from ..registry import ManeuverType, register
from .sis import resolve_amplitude, sis_a

# The simulation side (numpy, the metrics, the plant) loads when a run is set up: ``esp check`` and
# planning load this module for its names and checks only.

KPI_COLUMNS = {
    "sine_with_dwell": (
        "r_peak_degps",
        "ratio_cos_1000",
        "ratio_cos_1750",
        "y_bos_1070_m",
        "max_brake_pressure_bar",
        "swd_pass",
    ),
}


def execute(ctx):
    from ... import metrics, store
    from .. import signals
    from ..setup import directions
    from .open_loop import setup as open_loop_setup

    m, spec = ctx.maneuver, ctx.spec
    a_sis, results = sis_a(ctx)
    if a_sis is None:
        return results
    if m.amplitudes == "series":
        amplitudes = list(signals.swd_amplitudes(a_sis))
    else:
        amplitudes = [resolve_amplitude(rule, a_sis, spec.maneuver_file, "amplitudes") for rule in m.amplitudes]
    ctx.expect(len(results) + len(directions(m.direction)) * len(amplitudes))
    series_runs = []
    for direction in directions(m.direction):
        name = f"{m.name}: {'left' if direction > 0 else 'right'}"
        for amplitude in amplitudes:
            run = open_loop_setup(m, ctx.vehicle, ctx.plant, amplitude, direction)
            extra = run.extra

            def compute(ts, status, extra=extra, amplitude=amplitude):
                return metrics.swd_metrics(
                    ts, extra["bos"], extra["cos"], amplitude, a_sis, ctx.vehicle.masses.mass, filter=m.metrics.filter
                )

            details = {"series": name, "amplitude": amplitude, "direction": extra["direction"], "a_sis": a_sis}
            series_runs.append((name, ctx.single(run, details, compute, frame=False)))
    # The series verdict on every row of it; a series whose runs all failed is stored with a verdict
    # saying so (metrics.SWD_NOT_JUDGED) and the suite goes on.
    for name in dict.fromkeys(n for n, _ in series_runs):
        rows = [r.row for n, r in series_runs if n == name]
        verdict = metrics.swd_series_verdict(rows)
        for n, r in series_runs:
            if n == name and r.row.get("series_verdict") != verdict:
                r.row["series_verdict"] = verdict
                if ctx.store_dir is not None:  # stored (now or before): only its row changes
                    store.rewrite_row(ctx.store_dir, r.row)
    return results + [r for _, r in series_runs]


@functools.lru_cache(maxsize=64)
def _linear_a(vehicle_file: str, speed: float) -> float:
    """A (rad, steering wheel) as the linear single-track model gives it: 0.3 g at ``speed``."""
    from ...characteristics import single_track
    from ...constants import G
    from ...vehicle.model import load_vehicle

    vehicle, plant = load_vehicle(vehicle_file)
    return 0.3 * G / (speed * single_track(vehicle, plant).yaw_rate_gain(speed)) * vehicle.steering.ratio


def expected_runs(spec) -> int:
    """The SIS runs and the series' runs, for the progress bar: with ``amplitudes: series`` the count
    depends on A, estimated from the linear model (the plant's A is a little larger: a run or two
    fewer); the bar takes the true count when the specification ends."""
    from .. import signals
    from ..setup import directions

    m = spec.maneuver
    n_sis = len(directions(m.sis.direction))
    if m.amplitudes != "series":
        return n_sis + len(directions(m.direction)) * len(m.amplitudes)
    try:
        a_sis = _linear_a(str(spec.vehicle_file), m.sis.speed)
    except Exception:  # noqa: BLE001 - an estimate only: the run itself reports a bad vehicle
        a_sis = 0.5  # rad, about 29 deg: a typical passenger car's A
    return n_sis + len(directions(m.direction)) * len(signals.swd_amplitudes(a_sis))


register(
    ManeuverType(("sine_with_dwell",), execute, KPI_COLUMNS, comparison="sine_with_dwell", expected_runs=expected_runs)
)

"""FMVSS 126 / UN R140 sine with dwell (STANDARDS.md §1): the slowly increasing steer finds A,
then a 0.7 Hz sine with a 500 ms dwell at each amplitude (1.5A in steps of 0.5A up to
max(6.5A, 270 deg), capped at 300 deg, or the file's own list), each direction a series.

Metrics per run: peak yaw rate, the yaw-rate ratios at COS + 1.00 s and + 1.75 s, the lateral
displacement at BOS + 1.07 s, pass; the series' verdict on every row of it.
"""

from __future__ import annotations

from ... import metrics, store
from .. import signals
from ..registry import ManeuverType, register
from ..setup import directions
from .open_loop import setup as open_loop_setup
from .sis import resolve_amplitude, sis_a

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
    m, spec = ctx.maneuver, ctx.spec
    a_sis, results = sis_a(ctx)
    if a_sis is None:
        return results
    if m.amplitudes == "series":
        amplitudes = list(signals.swd_amplitudes(a_sis))
    else:
        amplitudes = [resolve_amplitude(rule, a_sis, spec.maneuver_file, "amplitudes") for rule in m.amplitudes]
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
            series_runs.append((name, ctx.single(run, details, compute)))
    # the series verdict on every row of it
    for name in {n for n, _ in series_runs}:
        rows = [r.row for n, r in series_runs if n == name]
        verdict = metrics.swd_series_verdict(rows)
        for n, r in series_runs:
            if n == name and r.row.get("series_verdict") != verdict:
                r.row["series_verdict"] = verdict
                if ctx.store_dir is not None and not r.skipped:
                    store.write_run(ctx.store_dir, r.row, r.timeseries)
                elif ctx.store_dir is not None:
                    store.write_run(ctx.store_dir, r.row, store.read_timeseries(ctx.store_dir, [r.row["run_id"]]))
    return results + [r for _, r in series_runs]


register(ManeuverType(("sine_with_dwell",), execute, KPI_COLUMNS, comparison="sine_with_dwell"))

"""Sine steer: a continuous sinusoidal steering-wheel input at a held speed, open loop, for a
whole number of periods, then straight ahead (ISO 7401's continuous sinusoidal input without its
frequency sweep; STANDARDS.md has no such test, so the figures are the maneuver file's choices)::

    SWA(t) = s A sin(2 pi f (t - t0))   for t0 <= t < t0 + cycles / f,   else 0

with t0 = 1 s, s = +1 to the left first (``direction``), f = ``frequency`` and A the amplitude.
The run lasts t0 + cycles / f + 3 s (the car settles; :func:`esp_cli.config.maneuver.run_durations`).

Amplitude: an angle (``amplitude: 30 deg``), a multiple of the SIS result (``1.36 A``), or by
default the one at which the car without ESP reaches a peak |a_y| of ``target_ay`` (m/s^2)::

    A_0 = target_ay / (v r/delta(v)) i_L                 (linear single-track steady-state gain)
    A_k+1 = A_k target_ay / max|a_y|(A_k)               (the plant's own peak, no ESP)

stopped when the peak is within :data:`TOLERANCE` of the target (at most :data:`MAX_RUNS` runs;
the last ratio is applied to the last run's amplitude). The steady-state gain alone is not
enough: a car's a_y answers a sine with a gain that falls with frequency. The bundled cars reach
81 / 52 / 39 % (BMW), 83 / 61 / 49 % (Escort) and 78 / 53 / 40 % (Vanagon) of 4 m/s^2 at 0.5, 1
and 1.5 Hz with the steady-state gain's amplitude, and the 2-DOF single-track model (no tyre lag)
predicts 80 / 41 / 22 % for the BMW: right at 0.5 Hz, far off above, so the plant is asked. The
search runs the plant as the run itself does (same setup, same road, no ESP:
``Context.records_without_esp``), on the simulated car (a Monte Carlo sample's own), so every
variant of a comparison gets the same amplitude; it is cached per process (a resumed suite
searches again: two or three runs of the plant per car and frequency).

Metrics: the peaks of every run (max |a_y|, |β|, |r|) and ``target_ay_ratio``, the peak |a_y| over
the target (the search's own figure for the run without ESP).
"""

from __future__ import annotations

import json
import math
from typing import TYPE_CHECKING

from ...constants import PLANT_STEP_S
from ..registry import ManeuverType, register
from .sis import resolve_amplitude, sis_a

if TYPE_CHECKING:
    import numpy as np

# The simulation side (numpy, the plant, the single-track model) loads when a run is set up: ``esp
# check`` and planning load this module for its names and checks only.

START = 1.0  # s: the steering starts here
SETTLE = 3.0  # s after the last period
TOLERANCE = 0.01  # relative error of the peak |a_y| at which the search stops
MAX_RUNS = 4  # runs of the plant the search may make

KPI_COLUMNS = {
    "sine_steer": ("max_abs_ay_mps2", "target_ay_ratio", "max_abs_beta_deg", "max_abs_yaw_rate_degps"),
}

_CACHE: dict[str, float] = {}


def steering(t: np.ndarray, amplitude: float, direction: float, frequency: float, cycles: int) -> np.ndarray:
    """SWA (rad) at times ``t`` (s): the module docstring's signal."""
    import numpy as np

    on = (t >= START) & (t < START + cycles / frequency)
    return np.where(on, direction * amplitude * np.sin(2.0 * math.pi * frequency * (t - START)), 0.0)


def setup(m, plant, amplitude: float, direction: float):
    """The open-loop run of ``m`` at ``amplitude`` (rad) to ``direction`` (+1 left), speed held."""
    import numpy as np

    from ...vehicle import signals as s
    from ..setup import base, speed_mode

    duration = m.duration or START + m.cycles / m.frequency + SETTLE
    run = base(plant, m, duration)
    t = np.arange(run.actuation.shape[0]) * PLANT_STEP_S
    run.actuation[:, s.SWA] = steering(t, amplitude, direction, m.frequency, m.cycles)
    speed_mode(run, m, "hold", START)
    run.extra = {"amplitude": amplitude, "direction": "left" if direction > 0 else "right"}
    return run


def linear_amplitude(m, vehicle, plant) -> float:
    """A_0 (rad, steering wheel): ``target_ay`` from the linear single-track steady-state gain."""
    from ...characteristics import single_track

    st = single_track(vehicle, plant)
    return m.target_ay / (m.speed * st.yaw_rate_gain(m.speed)) * vehicle.steering.ratio


def peak_ay(ctx, amplitude: float, direction: float) -> float:
    """max |a_y| (m/s^2) of the run at ``amplitude`` on the simulated car without ESP, sampled at
    the maneuver's output rate like the stored run."""
    import numpy as np

    from ...vehicle import signals as s

    records = ctx.records_without_esp(setup(ctx.maneuver, ctx.plant, amplitude, direction))
    return float(np.max(np.abs(records[:, s.S_AY]))) if records.size else math.nan


def target_amplitude(ctx, direction: float) -> float:
    """The amplitude (rad) at which the car without ESP peaks at ``target_ay`` (module docstring)."""
    m = ctx.maneuver
    payload = m.model_dump(mode="json", exclude={"name", "description", "faults", "sensor_seed"})
    key = json.dumps([ctx.car_print, payload, direction], sort_keys=True, default=float)
    if key in _CACHE:
        return _CACHE[key]
    amplitude = linear_amplitude(m, ctx.vehicle, ctx.plant)
    for _ in range(MAX_RUNS):
        peak = peak_ay(ctx, amplitude, direction)
        if not (math.isfinite(peak) and peak > 0.0):
            break  # a run that diverged: keep the last amplitude, the run itself reports it
        ratio = m.target_ay / peak
        if abs(ratio - 1.0) <= TOLERANCE:
            break
        amplitude *= ratio
    _CACHE[key] = amplitude
    return amplitude


def execute(ctx):
    import numpy as np

    from ... import metrics
    from ..setup import directions

    m = ctx.maneuver
    results = []
    a_sis = None
    if m.amplitude is not None and m.amplitude[0] == "A":
        a_sis, results = sis_a(ctx)
        if a_sis is None:
            return results
    for direction in directions(m.direction):
        if m.amplitude is None:
            amplitude = target_amplitude(ctx, direction)
        else:
            amplitude = resolve_amplitude(m.amplitude, a_sis, ctx.spec.maneuver_file, "amplitude")
        run = setup(m, ctx.plant, amplitude, direction)

        def compute(ts, status):
            ay = metrics.column(ts, "ay")
            peak = float(np.nanmax(np.abs(ay))) if ay.size else math.nan
            return {"target_ay_ratio": peak / m.target_ay if m.amplitude is None else None}

        details = {"amplitude": amplitude, "direction": run.extra["direction"]}
        if a_sis is not None:
            details["a_sis"] = a_sis
        results.append(ctx.single(run, details, compute, frame=False))
    return results


register(ManeuverType(("sine_steer",), execute, KPI_COLUMNS))

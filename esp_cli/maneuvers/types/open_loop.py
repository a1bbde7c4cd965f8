"""Open-loop steering maneuvers (STANDARDS.md §3): fishhook, J-turn, ISO 7401 step steer, ISO
4138 steady-state circle (constant speed, stepped steering) and a held constant steer. The
steering-wheel angle is prescribed from 1 s; the throttle is released at the first ramp
(fishhook, J-turn) or the speed held (step steer, circle, constant steer).

===============  =====================================================  ==============================
type             steering signal                                        metrics
===============  =====================================================  ==============================
fishhook         6.5A (or the file's) at 720 deg/s, countersteer held    max |β|, roll, |a_y|
j_turn           a ramp to the amplitude at 500 deg/s, held              max |β|, roll, |a_y|
step_steer       a 0.15 s ramp to the amplitude (or to the SWA of         ISO 7401 response and peak
                 ``target_ay`` from the linear single-track gain)        times, overshoot, TB factor
steady_circle    steps of ``ay_step`` up to ``ay_max``, each held         understeer gradient (ISO 4138)
constant_steer   one held SWA at the held speed                         steady r, β, a_y
===============  =====================================================  ==============================

The sine with dwell uses :func:`setup` for its runs.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from ...constants import PLANT_STEP_S
from ..registry import ManeuverType, register
from .sis import resolve_amplitude, sis_a

if TYPE_CHECKING:
    from ...metrics import Trace

# The simulation side (numpy, the metrics, the plant) loads when a run is set up: ``esp check`` and
# planning load this module for its names and checks only.

NAMES = ("fishhook", "j_turn", "step_steer", "steady_circle", "constant_steer")
KPI_COLUMNS = {
    "fishhook": ("max_abs_beta_deg", "max_roll_deg", "max_abs_ay_mps2"),
    "j_turn": ("max_abs_beta_deg", "max_roll_deg", "max_abs_ay_mps2"),
    "step_steer": ("t_response_s", "t_peak_s", "overshoot", "tb_factor"),
    "steady_circle": ("understeer_gradient_deg_per_g", "max_abs_ay_mps2"),
    "constant_steer": ("steady_yaw_rate_degps", "steady_side_slip_deg", "steady_ay_mps2"),
}
START = 1.0  # s: the steering starts here


def setup(m, vehicle, plant, amplitude: float, direction: float):
    """The open-loop run of ``m`` at ``amplitude`` (rad, steering wheel) to ``direction`` (+1 left)."""
    import numpy as np

    from ...characteristics import single_track
    from ...vehicle import signals as s
    from .. import signals
    from ..setup import base, speed_mode

    start = START
    t_end = {
        "sine_with_dwell": start + 1.0 / m.frequency + (m.dwell if m.dwell is not None else 0.5) + 3.0,
        "fishhook": signals.fishhook_times(
            amplitude,
            start,
            m.rate or math.radians(720.0),
            m.dwell if m.dwell is not None else 0.25,
            m.countersteer_hold,
        )[-1]
        + 3.0,
        "j_turn": start + 6.0,
        "step_steer": start + 6.0,
        "constant_steer": start + 8.0,
    }
    if m.type == "steady_circle":
        levels = np.arange(m.ay_step, m.ay_max + 1e-9, m.ay_step)
        t_end["steady_circle"] = start + len(levels) * m.hold
    duration = m.duration or t_end[m.type]
    run = base(plant, m, duration)
    t = np.arange(run.actuation.shape[0]) * PLANT_STEP_S
    extra: dict = {"amplitude": amplitude, "direction": "left" if direction > 0 else "right"}
    if m.type == "sine_with_dwell":
        dwell = m.dwell if m.dwell is not None else 0.5
        run.actuation[:, s.SWA] = signals.sine_with_dwell(t, amplitude, direction, start, m.frequency, dwell)
        bos, cos = signals.sine_with_dwell_times(amplitude, direction, start, m.frequency, dwell)
        extra.update(bos=bos, cos=cos)
        speed_mode(run, m, "coast", start)
    elif m.type == "fishhook":
        rate = m.rate or math.radians(720.0)
        run.actuation[:, s.SWA] = signals.fishhook(
            t,
            amplitude,
            direction,
            start,
            rate=rate,
            dwell=m.dwell if m.dwell is not None else 0.25,
            countersteer_hold=m.countersteer_hold,
        )
        speed_mode(run, m, "coast", start)
    elif m.type == "j_turn":
        run.actuation[:, s.SWA] = direction * signals.j_turn(t, amplitude, start, m.rate or math.radians(500.0))
        speed_mode(run, m, "coast", start)
    elif m.type == "step_steer":
        run.actuation[:, s.SWA] = direction * signals.ramp_step(t, amplitude, start, m.ramp_time)
        speed_mode(run, m, "hold", start)
    elif m.type == "constant_steer":
        run.actuation[:, s.SWA] = direction * signals.j_turn(t, amplitude, start, math.radians(100.0))
        speed_mode(run, m, "hold", start)
    elif m.type == "steady_circle":
        st = single_track(vehicle, plant)
        levels = np.arange(m.ay_step, m.ay_max + 1e-9, m.ay_step)
        swa = np.zeros_like(t)
        for k, ay in enumerate(levels):
            delta = ay / (m.speed * st.yaw_rate_gain(m.speed))
            swa[t >= start + k * m.hold] = direction * delta * vehicle.steering.ratio
        run.actuation[:, s.SWA] = swa
        extra.update(levels=levels, start=start)
    run.extra = extra
    return run


def execute(ctx):
    from ... import metrics
    from ...characteristics import single_track
    from ..setup import directions

    m, vehicle, plant = ctx.maneuver, ctx.vehicle, ctx.plant
    results = []
    a_sis = None
    rules = [m.amplitude] if m.amplitude is not None else []
    if m.type == "fishhook" and not rules:
        rules = [("A", 6.5)]
    if any(kind == "A" for kind, _ in rules):
        a_sis, results = sis_a(ctx)
        if a_sis is None:
            return results
    for direction in directions(m.direction):
        if m.type == "steady_circle":
            amplitude = 0.0
        elif m.type == "step_steer" and not rules:
            st = single_track(vehicle, plant)
            amplitude = m.target_ay / (m.speed * st.yaw_rate_gain(m.speed)) * vehicle.steering.ratio
        else:
            amplitude = resolve_amplitude(rules[0], a_sis, ctx.spec.maneuver_file, "amplitude")
        run = setup(m, vehicle, plant, amplitude, direction)
        extra = run.extra

        def compute(ts, status, extra=extra):
            if m.type == "step_steer":
                return metrics.step_steer_metrics(ts)
            if m.type == "steady_circle":
                return {"understeer_gradient_deg_per_g": circle_gradient(ts, extra, m, vehicle)}
            if m.type == "constant_steer":
                return metrics.steady_values(ts)
            return {}

        details = {"amplitude": amplitude, "direction": extra["direction"]}
        if m.type == "steady_circle":
            details.pop("amplitude")
        results.append(ctx.single(run, details, compute, frame=False))
    return results


def circle_gradient(ts: Trace, extra: dict, m, vehicle) -> float:
    """Steady points: the mean of the last second of every held steering step."""
    import numpy as np

    from ... import metrics

    t = metrics.column(ts, "t")
    ay, swa, v = [], [], []
    for k in range(len(extra["levels"])):
        end = extra["start"] + (k + 1) * m.hold
        window = (t > end - 1.0) & (t <= end)
        if window.any():
            ay.append(abs(metrics.column(ts, "ay")[window].mean()))
            swa.append(abs(metrics.column(ts, "delta_sw")[window].mean()))
            v.append(metrics.column(ts, "v")[window].mean())
    return metrics.understeer_gradient(
        np.array(ay), np.array(swa), float(np.mean(v)), vehicle.steering.ratio, vehicle.geometry.wheelbase
    )


register(ManeuverType(NAMES, execute, KPI_COLUMNS))

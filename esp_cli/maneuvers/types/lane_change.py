"""ISO 3888-1 double lane change, ISO 3888-2 obstacle avoidance, the GB/T 30677 low-μ lane
change (STANDARDS.md §2) and a single lane change (ISO 3888-1's first half, the transition a
parameter: :func:`esp_cli.maneuvers.courses.single_lane_change`): the preview driver follows the
course's centre line through cone gates computed from the vehicle's width
(:mod:`esp_cli.maneuvers.courses`); and a slalom (:func:`esp_cli.maneuvers.courses.slalom`), its
path weaving through cones on a line, a cone hit a body corner on the cone's side of its base.

Setup: straight running from ``course.run_up`` m before the first gate, the run lasting until
150 m and 2 s past the last gate (to see the car settle, or not). ISO 3888-1 holds the speed;
ISO 3888-2 and the low-μ course release the throttle at the entry; the single lane change holds
the speed (a lane change in traffic), and so does the slalom; a slalom with ``direction: both``
makes two runs, the first cone passed on either side.

Metrics: cone lines hit (gate boundaries a body corner crossed, each gate × side once), max |β|
over the run and inside the course, lateral deviation from the centre line in the course, exit
speed, the course passed (no cone line hit and not spun); annotations for the report: where each
hit boundary was crossed.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from ..registry import ManeuverType, register

if TYPE_CHECKING:
    from .. import courses

# The simulation side (numpy, the metrics, the plant) loads when a run is set up: ``esp check`` and
# planning load this module for its names and checks only.

NAMES = ("iso3888_1", "iso3888_2", "iso3888_1_low_mu", "single_lane_change", "slalom")
KPI_COLUMNS = {
    "iso3888_1": (
        "cone_hits",
        "max_abs_beta_course_deg",
        "max_abs_beta_deg",
        "max_brake_pressure_bar",
        "abs_active_s",
        "stabilisation_time_s",
        "swa_travel_deg",
        "exit_speed_mps",
    ),
    "iso3888_2": (
        "cone_hits",
        "max_abs_beta_deg",
        "max_abs_yaw_rate_degps",
        "max_lateral_deviation_m",
        "exit_speed_mps",
    ),
    "iso3888_1_low_mu": ("cone_hits", "max_abs_beta_deg", "max_lateral_deviation_m", "exit_speed_mps"),
    "single_lane_change": ("cone_hits", "max_abs_beta_deg", "max_abs_ay_mps2", "max_lateral_deviation_m"),
    "slalom": ("cone_hits", "max_abs_beta_deg", "max_abs_ay_mps2", "max_lateral_deviation_m"),
}


def course(m, width: float, side: float = 1.0) -> courses.Course | courses.Slalom:
    """The maneuver's cone course for a vehicle of ``width`` m (validated against the road); a
    slalom's first cone passed on ``side`` (+1: the car goes left first)."""
    from .. import courses

    if m.type == "slalom":
        c = m.course
        layout = courses.slalom(width, c.spacing, c.cones, c.clearance, side)
        needed = layout.road_width_needed(width)
        if c.road_width is not None and needed > c.road_width:
            raise ValueError(
                f"{layout.name}: the body sweeps {needed:.4f} m (2 x amplitude {layout.amplitude:.4f} m + width), "
                f"{needed - c.road_width:.4f} m more than a {c.road_width:.4f} m road"
            )
        return layout
    if m.type == "iso3888_1":
        layout = courses.iso3888_1(width, exit_length=m.course.exit_length, offset=m.course.offset)
    elif m.type == "iso3888_2":
        layout = courses.iso3888_2(width)
    elif m.type == "single_lane_change":
        c = m.course
        layout = courses.single_lane_change(width, c.transition, c.exit_length, c.offset, c.lane_width)
    else:
        layout = courses.iso3888_1_low_mu(width)
    courses.validate_course(layout, m.course.road_width)
    return layout


def setup(m, vehicle, plant, side: float = 1.0):
    import numpy as np

    from ...simulate import STEER_PATH
    from ..setup import base, speed_mode

    layout = course(m, vehicle.geometry.width, side)
    run_up = m.course.run_up
    duration = m.duration or (run_up + layout.length + 150.0) / m.speed + 2.0
    result = base(plant, m, duration, x0=-run_up)
    x = np.arange(-run_up - 20.0, layout.length + 200.0, 0.25)
    result.path_x, result.path_y = x, layout.centre_line(x)
    result.steer_mode = STEER_PATH
    held = m.type in ("iso3888_1", "single_lane_change", "slalom")
    speed_mode(result, m, "hold" if held else "coast", run_up / m.speed)
    result.heading = layout.heading
    result.extra = {"course": layout}
    return result


def execute(ctx):
    from ..setup import directions

    if ctx.maneuver.type != "slalom":
        return [_one(ctx, 1.0, {})]
    return [
        _one(ctx, side, {"direction": "left" if side > 0 else "right"}) for side in directions(ctx.maneuver.direction)
    ]


def _one(ctx, side: float, details: dict):
    import numpy as np

    from ... import metrics

    m, vehicle = ctx.maneuver, ctx.vehicle
    run = setup(m, vehicle, ctx.plant, side)
    layout = run.extra.pop("course")
    body = vehicle.geometry
    ahead = 0.5 * (body.cg_to_front_axle - body.cg_to_rear_axle)  # body centre at mid-wheelbase (estimate)

    def compute(ts, status):
        spans = metrics.cone_hit_spans(ts, layout.gates, body.length, body.width, ahead)
        out = metrics.lane_change_metrics(
            ts, layout.gates, layout.centre_line, body.length, body.width, ahead, hit_spans=spans
        )
        out["course_passed"] = bool(out["cone_hits"] == 0 and status == "ok")
        x = metrics.column(ts, "x")
        inside = (x >= 0.0) & (x <= layout.length) & (metrics.column(ts, "v") > 2.0)
        beta = np.abs(metrics.column(ts, "beta")[inside])
        out["max_abs_beta_course_deg"] = math.degrees(float(beta.max())) if beta.size else None
        out["annotations"] = {"cone_hits": [[section, side, x0, x1] for section, side, x0, x1 in spans]}
        return out

    gates = [[g.x_start, g.x_end, g.y_min, g.y_max] for g in layout.gates]
    return ctx.single(run, {"course": layout.name, "gates": gates, **details}, compute, frame=False)


def extent(spec, vehicle):
    """The ground the course covers (m): the patches must touch it. A layout that does not fit
    the road is refused here, naming the field."""
    from ...errors import InputError
    from .. import courses

    m = spec.maneuver
    try:
        layout = course(m, vehicle.geometry.width)
    except ValueError as exc:
        field_name = "course.road_width" if m.course.road_width is not None else "course"
        raise InputError(
            spec.maneuver_file, field_name, f"for {vehicle.name} (width {vehicle.geometry.width:.3f} m): {exc}"
        ) from None
    if isinstance(layout, courses.Slalom):  # its gates are open on the far side: the path's sweep
        half = 0.5 * layout.road_width_needed(vehicle.geometry.width)
        y_range = (-half - 5.0, half + 5.0)
    else:
        y_range = (min(g.y_min for g in layout.gates) - 5.0, max(g.y_max for g in layout.gates) + 5.0)
    return (-m.course.run_up, layout.length + 40.0), y_range


register(ManeuverType(NAMES, execute, KPI_COLUMNS, comparison="lane_change", extent=extent))

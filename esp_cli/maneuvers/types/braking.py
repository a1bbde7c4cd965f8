"""Straight and split-μ braking (STANDARDS.md §4): the driver brakes with ``pedal`` bar from
``brake_at`` s (the ABS regulating each wheel), steering held straight, or following a straight
path with the preview driver when the file gives one. Split μ: the ``high_side`` half of the road
has ``mu_high``.

Metrics: stopping distance, mean deceleration, yaw deviation, heading change, lateral drift.
"""

from __future__ import annotations

from ...constants import G
from ..registry import ManeuverType, register

# The simulation side (numpy, the metrics, the plant) loads when a run is set up: ``esp check`` and
# planning load this module for its names and checks only.

NAMES = ("straight_braking", "split_mu_braking")
KPI_COLUMNS = {
    "straight_braking": ("stopping_distance_m", "mean_deceleration_mps2", "yaw_deviation_deg"),
    "split_mu_braking": ("stopping_distance_m", "mean_deceleration_mps2", "yaw_deviation_deg", "heading_change_deg"),
}


def setup(m, plant):
    import numpy as np

    from ...road import split_mu_patches
    from ...simulate import STEER_PATH
    from ..setup import base, speed_mode

    v = m.speed
    duration = m.duration or m.brake_at + v / (0.5 * m.road.mu * G) + 3.0
    run = base(plant, m, duration)
    if m.type == "split_mu_braking":
        split = split_mu_patches(m.high_side, m.mu_high)
        run.patches = np.vstack([run.patches, split]) if run.patches.size else split
    if m.driver.path_follower is not None:
        x = np.arange(-50.0, v * duration + 100.0, 0.5)
        run.path_x, run.path_y = x, np.zeros_like(x)
        run.steer_mode = STEER_PATH
    speed_mode(run, m, "brake", m.brake_at)
    run.extra = {"brake_at": m.brake_at}
    return run


def execute(ctx):
    from ... import metrics

    m = ctx.maneuver
    compute = lambda ts, status: metrics.braking_metrics(ts, m.brake_at)  # noqa: E731
    return [ctx.single(setup(m, ctx.plant), {}, compute, frame=False)]


register(ManeuverType(NAMES, execute, KPI_COLUMNS))

"""A maneuver type is one module in a registry: a type registered here, in the test, runs end to
end — `esp check` accepts its file, the planner and the runner run it into a store, its KPI
columns reach the terminal's table and the report — with no edit anywhere else."""

from __future__ import annotations

import math
import re

import numpy as np
import yaml

from conftest import BMW
from esp_cli import metrics, store, suites
from esp_cli.characteristics import single_track
from esp_cli.constants import PLANT_STEP_S
from esp_cli.maneuvers import registry
from esp_cli.maneuvers.setup import base
from esp_cli.reporting.build import build_report
from esp_cli.vehicle import signals as s
from esp_cli.vehicle.model import load_vehicle

NAME = "test_held_ramp"
SWA = math.radians(20.0)  # rad at the steering wheel: linear range at 60 km/h


def _execute(ctx):
    """A 0.5 s ramp to 20° of steering-wheel angle from 1 s, held: the car settles on a circle."""
    m = ctx.maneuver
    run = base(ctx.plant, m, m.duration)
    t = np.arange(run.actuation.shape[0]) * PLANT_STEP_S
    run.actuation[:, s.SWA] = SWA * np.clip((t - 1.0) / 0.5, 0.0, 1.0)

    def compute(ts, status):
        return metrics.steady_values(ts)

    return [ctx.single(run, {"amplitude": SWA, "direction": "left"}, compute)]


def test_a_type_registered_in_a_test_runs_into_the_store_and_the_report(tmp_path):
    columns = ("steady_yaw_rate_degps", "steady_ay_mps2")
    registry.register(registry.ManeuverType((NAME,), _execute, {NAME: columns}))
    maneuver = tmp_path / "ramp.yaml"
    maneuver.write_text(yaml.safe_dump({
        "name": "held ramp", "type": NAME, "speed": "60 km/h", "duration": "8 s", "driver": {"open_loop": {}},
    }))  # fmt: skip
    (spec,) = suites.plan(maneuver)
    assert spec.maneuver.type == NAME
    lines = suites.run_target(maneuver, None, "redesigned", tmp_path / "store", False)
    assert any("steady_yaw_rate_degps" in line for line in lines)  # the type's KPI columns on the terminal
    (row,) = store.read_runs(tmp_path / "store").to_dict("records")
    assert row["maneuver_type"] == NAME and row["status"] == "ok"
    # physics: the held 20° settles at the linear single-track yaw rate (a_y ≈ 1.3 m/s²)
    vehicle, plant = load_vehicle(BMW)
    st = single_track(vehicle, plant)
    v = 60 / 3.6
    expected = math.degrees(st.yaw_rate_gain(v) * SWA / vehicle.steering.ratio)
    assert abs(row["steady_yaw_rate_degps"]) == pytest_approx(expected, rel=0.05)
    page = build_report(tmp_path / "store", tmp_path / "report", explore=False).read_text()
    headers = re.findall(r"<th>([^<]*)</th>", page)
    assert "steady yaw rate (deg/s)" in headers and "steady a_y (m/s²)" in headers


def pytest_approx(value, rel):
    import pytest

    return pytest.approx(value, rel=rel)

"""A maneuver type is one module in a registry. A module written here into a folder on the types
package's path (as a new file in ``esp_cli/maneuvers/types/`` would be) runs end to end with no
edit anywhere else: its maneuver file validates, the planner and the runner run it into a store
with its own metric column, its KPI columns reach the terminal's table and the report."""

from __future__ import annotations

import math
import re
import textwrap

import pytest
import yaml

from conftest import BMW
from esp_cli import store, suites
from esp_cli.characteristics import single_track
from esp_cli.maneuvers import registry, types
from esp_cli.reporting.build import build_report
from esp_cli.vehicle.model import load_vehicle

MODULE = '''
"""A 0.5 s ramp to 20 deg of steering-wheel angle from 1 s, held: the car settles on a circle."""
import math

import numpy as np

from esp_cli import metrics
from esp_cli.constants import PLANT_STEP_S
from esp_cli.maneuvers.registry import ManeuverType, register
from esp_cli.maneuvers.setup import base
from esp_cli.vehicle import signals as s

SWA = math.radians(20.0)


def execute(ctx):
    m = ctx.maneuver
    run = base(ctx.plant, m, m.duration)
    t = np.arange(run.actuation.shape[0]) * PLANT_STEP_S
    run.actuation[:, s.SWA] = SWA * np.clip((t - 1.0) / 0.5, 0.0, 1.0)

    def compute(ts, status):
        out = metrics.steady_values(ts)
        out["ramp_peak_yaw_rate_degps"] = math.degrees(float(np.abs(ts["yaw_rate"]).max()))
        return out

    return [ctx.single(run, {"amplitude": SWA, "direction": "left"}, compute)]


register(ManeuverType(
    ("test_held_ramp",), execute,
    {"test_held_ramp": ("steady_yaw_rate_degps", "ramp_peak_yaw_rate_degps")},
    metric_columns={"ramp_peak_yaw_rate_degps": "float64"},
    labels={"ramp_peak_yaw_rate_degps": ("peak yaw rate of the ramp", "deg/s")},
))
'''


@pytest.fixture
def new_type_file(tmp_path, monkeypatch):
    folder = tmp_path / "more_types"
    folder.mkdir()
    (folder / "held_ramp.py").write_text(textwrap.dedent(MODULE), encoding="utf-8")
    # the built-ins first: a walk inside the test would import their modules into the copy of the
    # registry below only, and later tests would find no built-in type (their modules imported)
    registry.names()
    monkeypatch.setattr(types, "__path__", [*types.__path__, str(folder)])
    monkeypatch.setattr(registry, "_LOADED", False)  # as in a fresh process: the registry walks the package
    # the registration outlives the test otherwise: restore the store's columns and the registry
    monkeypatch.setattr(store, "METRIC_COLUMNS", dict(store.METRIC_COLUMNS))
    monkeypatch.setattr(store, "RUN_COLUMNS", dict(store.RUN_COLUMNS))
    monkeypatch.setattr(store, "RUN_SCHEMA", store.RUN_SCHEMA)
    monkeypatch.setattr(registry, "_TYPES", dict(registry._TYPES))
    yield folder
    import sys

    sys.modules.pop("esp_cli.maneuvers.types.held_ramp", None)


def test_a_new_type_file_runs_into_the_store_and_the_report(tmp_path, new_type_file):
    maneuver = tmp_path / "ramp.yaml"
    maneuver.write_text(yaml.safe_dump({
        "name": "held ramp", "type": "test_held_ramp", "speed": "60 km/h", "duration": "8 s",
        "driver": {"open_loop": {}},
    }))  # fmt: skip
    (spec,) = suites.plan(maneuver)  # validates: the file's type name is known without any import here
    assert spec.maneuver.type == "test_held_ramp"
    lines = suites.run_target(maneuver, None, "redesigned", tmp_path / "store", False)
    assert any("ramp_peak_yaw_rate_degps" in line for line in lines)  # the type's KPI columns on the terminal
    (row,) = store.read_runs(tmp_path / "store").to_dict("records")
    assert row["maneuver_type"] == "test_held_ramp" and row["status"] == "ok"
    # physics: the held 20 deg settles at the linear single-track yaw rate (a_y about 1.3 m/s^2)
    vehicle, plant = load_vehicle(BMW)
    st = single_track(vehicle, plant)
    expected = math.degrees(st.yaw_rate_gain(60 / 3.6) * math.radians(20.0) / vehicle.steering.ratio)
    assert abs(row["steady_yaw_rate_degps"]) == pytest.approx(expected, rel=0.05)
    assert row["ramp_peak_yaw_rate_degps"] >= abs(row["steady_yaw_rate_degps"])  # its own column, stored
    page = build_report(tmp_path / "store", tmp_path / "report", explore=False).read_text()
    headers = re.findall(r"<th>([^<]*)</th>", page)
    assert "steady yaw rate (deg/s)" in headers and "peak yaw rate of the ramp (deg/s)" in headers


def test_an_unknown_type_names_the_known_ones(tmp_path):
    maneuver = tmp_path / "bad.yaml"
    maneuver.write_text(yaml.safe_dump({"name": "x", "type": "nonsense", "speed": 10, "driver": {"open_loop": {}}}))
    with pytest.raises(Exception) as err:
        suites.plan(maneuver)
    assert "unknown maneuver type 'nonsense'" in str(err.value) and "iso3888_1" in str(err.value)

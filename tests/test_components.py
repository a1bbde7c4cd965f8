"""Steering geometry, powertrain, road patches and brake hydraulics against hand results."""

from __future__ import annotations

import math

import numpy as np
import pytest

from esp_cli.config.vehicle import MAX_GEARS, MAX_MAP_ROWS
from esp_cli.road import patch, split_mu_patches
from esp_cli.vehicle.brakes import hydraulics_update
from esp_cli.vehicle.powertrain import (
    engine_torque,
    fixed_gears,
    fixed_table,
    initial_gear,
    interpolate,
    select_gear,
)
from esp_cli.vehicle.road import friction_at
from esp_cli.vehicle.steering import toe_tangents
from esp_cli.vehicle.trig import atan, cos_sin, sin, sin_n_atan


@pytest.mark.parametrize("swa_deg", [10.0, 90.0, 360.0])
def test_full_ackermann_geometry(swa_deg):
    """k_A = 1: cot(delta_outer) - cot(delta_inner) = T / l (left turn: the left wheel is inner)."""
    l, track = 2.888, 1.558
    tan_left, tan_right = toe_tangents(math.radians(swa_deg), 16.0, 1.0, l, track)
    assert tan_left > tan_right > 0
    assert 1 / tan_right - 1 / tan_left == pytest.approx(track / l, rel=1e-12)


def test_parallel_steer_and_mirror():
    left, right = toe_tangents(math.radians(90), 16.0, 0.0, 2.888, 1.558)
    assert left == right
    assert math.atan(left) == pytest.approx(math.radians(90) / 16.0, rel=1e-14)
    l1, r1 = toe_tangents(math.radians(120), 16.0, 0.5, 2.888, 1.558)
    l2, r2 = toe_tangents(math.radians(-120), 16.0, 0.5, 2.888, 1.558)
    assert (l2, r2) == (-r1, -l1)


def test_interpolation_matches_numpy():
    table = np.array([[80.0, 200.0], [160.0, 250.0], [300.0, 300.0], [600.0, 240.0]])
    for x in (0.0, 80.0, 100.0, 299.0, 450.0, 700.0):
        assert interpolate(table, x) == pytest.approx(np.interp(x, table[:, 0], table[:, 1]), rel=1e-14)


def test_fixed_size_tables_give_the_same_results():
    """The plant's padded tuples (last row repeated, 0.0 past the top gear) change nothing."""
    rows = [[80.0, 200.0], [160.0, 250.0], [300.0, 300.0], [600.0, 240.0]]
    table, padded = np.array(rows), fixed_table(rows)
    assert len(padded) == MAX_MAP_ROWS
    for x in np.linspace(0.0, 700.0, 141):
        assert interpolate(padded, x) == interpolate(table, x)
    gears = [4.0, 2.0, 1.0]
    assert fixed_gears(gears) == (4.0, 2.0, 1.0) + (0.0,) * (MAX_GEARS - 3)
    assert select_gear(3, 1000.0, fixed_gears(gears), 3.0, 600.0, 150.0) == 3  # no shift past the top gear
    assert select_gear(2, 1000.0, fixed_gears(gears), 3.0, 600.0, 150.0) == 3
    for speed in (1.0, 10.0, 30.0, 60.0):
        assert initial_gear(speed, 0.3, fixed_gears(gears), 3.0, 600.0, 150.0) == initial_gear(
            speed, 0.3, np.array(gears), 3.0, 600.0, 150.0
        )
    with pytest.raises(ValueError):
        fixed_table([[0.0, 1.0]] * (MAX_MAP_ROWS + 1))


def test_engine_torque_limit_and_drag():
    full = np.array([[0.0, 300.0], [700.0, 300.0]])
    drag = np.array([[0.0, 30.0], [700.0, 30.0]])
    assert engine_torque(1.0, 300.0, 1e6, full, drag, 680.0) == 300.0
    assert engine_torque(0.0, 300.0, 1e6, full, drag, 680.0) == -30.0  # closed throttle: drag
    assert engine_torque(1.0, 300.0, 0.0, full, drag, 680.0) == 0.0  # the ESP's limit caps it
    assert engine_torque(0.0, 300.0, 0.0, full, drag, 680.0) == 0.0  # and covers the drag: no engine braking
    assert engine_torque(1.0, 300.0, 120.0, full, drag, 680.0) == 120.0
    assert engine_torque(1.0, 690.0, 1e6, full, drag, 680.0) == -30.0  # rev limiter


def test_gears_cover_30_to_180_kmh(any_vehicle):
    """At every speed from 30 to 180 km/h (or top speed) some gear keeps the engine between
    idle and its maximum speed."""
    vehicle, plant = any_vehicle
    pt = vehicle.powertrain
    re = plant.p.re_f if pt.driven_axle == "front" else plant.p.re_r
    for kmh in range(30, 181, 5):
        omega = kmh / 3.6 / re
        engine = [omega * g * pt.final_drive for g in pt.gear_ratios]
        if kmh > 130 and min(engine) > pt.max_speed:
            continue  # beyond this car's top speed
        assert any(pt.idle_speed <= e <= pt.max_speed for e in engine), f"no gear at {kmh} km/h"


def test_shift_rules_have_hysteresis():
    gears = np.array([4.0, 2.0, 1.0])
    # just above the upshift speed in 1st: up; after the shift the engine is above downshift
    gear = select_gear(1, 600.0 / 4.0 / 3.0 + 1e-6, gears, 3.0, 600.0, 150.0)
    assert gear == 2
    assert select_gear(2, 600.0 / 4.0 / 3.0, gears, 3.0, 600.0, 150.0) == 2


def test_road_patches():
    patches = np.vstack([split_mu_patches("left", 0.8), patch(0.1, x0=50.0, x1=60.0)])
    assert friction_at(0.2, patches, 10.0, 1.0) == 0.8
    assert friction_at(0.2, patches, 10.0, -1.0) == 0.2
    assert friction_at(0.2, patches, 55.0, 1.0) == 0.1  # the later patch wins
    assert friction_at(0.2, patches, 60.0, -1.0) == 0.2  # half-open interval


def test_hydraulics_lag_and_rate_limits():
    """A step to 100 bar with a 30 ms lag and a 1200 bar/s limit: rate-limited first."""
    p, dt = 0.0, 1e-3
    history = []
    for _ in range(400):
        p = hydraulics_update(p, 100.0, 0.03, 1200.0, 2000.0, 150.0, dt)
        history.append(p)
    history = np.array(history)
    assert history[0] == pytest.approx(1.2)  # 1200 bar/s for one step
    assert np.all(np.diff(history) >= 0) and history.max() <= 100.0
    assert history[-1] == pytest.approx(100.0, abs=1e-3)
    # the linear lag region: 63 % of the remaining gap after one time constant
    k = np.argmax(history >= 50.0)
    assert (100 - history[k + 30]) / (100 - history[k]) == pytest.approx(math.exp(-1), rel=0.05)


def test_trig_helpers_agree_with_libm():
    for angle in np.linspace(-0.3, 0.3, 601):
        c, sn = cos_sin(angle)
        assert c == pytest.approx(math.cos(angle), abs=3e-16) and sn == pytest.approx(math.sin(angle), abs=3e-16)
    for n in (2.0005, 2.0, 1.3, 3.7):
        for x in np.linspace(0.0, 5.0, 201):
            assert sin_n_atan(n, x) == pytest.approx(math.sin(n * math.atan(x)), abs=1e-15)


def test_fast_atan_and_sin_agree_with_libm():
    """Within a few ulp of libm (measured: 2 for atan, 1 for sin), signed zeros and limits kept."""
    for x in np.concatenate([np.linspace(-30.0, 30.0, 60001), 10.0 ** np.linspace(-12.0, 12.0, 2401)]):
        assert abs(atan(x) - math.atan(x)) <= 3 * math.ulp(math.atan(x))
        assert abs(atan(-x) + atan(x)) == 0.0
    for x in np.linspace(-0.75 * math.pi, 0.75 * math.pi, 60001):
        assert abs(sin(x) - math.sin(x)) <= 2 * math.ulp(math.sin(x))
    assert sin(3.0) == math.sin(3.0)  # libm beyond 3 pi / 4
    assert math.copysign(1.0, atan(-0.0)) == math.copysign(1.0, sin(-0.0)) == -1.0
    assert atan(math.inf) == pytest.approx(math.pi / 2, rel=1e-16) and math.isnan(atan(math.nan))


def test_cos_c_atan_agrees_with_libm():
    from esp_cli.vehicle.trig import cos_c_atan

    for c in (0.9995, 1.0587, 1.0, 1.3, 0.7):
        for y in np.linspace(-20.0, 20.0, 801):
            assert cos_c_atan(c, y) == pytest.approx(math.cos(c * math.atan(y)), abs=5e-16)

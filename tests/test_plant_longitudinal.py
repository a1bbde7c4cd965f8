"""Braking, ABS, coast-down and standstill behaviour of the plant."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import assert_friction_ellipse, run
from esp_cli.characteristics import abs_stop
from esp_cli.constants import G
from esp_cli.road import split_mu_patches
from esp_cli.vehicle import signals as s
from esp_cli.vehicle.model import with_abs

V0 = 100 / 3.6


def full_braking(plant, mu, patches=None, duration=15.0):
    stop = abs_stop(plant, mu, V0, patches, duration)
    assert np.all(np.isfinite(stop.records))
    assert_friction_ellipse(stop.records)
    return stop


@pytest.mark.parametrize("mu", [1.0, 0.3])
def test_abs_braking_reaches_085_mu_g_without_locking(any_vehicle, mu):
    vehicle, plant = any_vehicle
    stop = full_braking(plant, mu)
    rec = stop.records
    assert rec[-1, s.S_V] < 0.05  # stopped
    assert stop.mfdd >= 0.85 * mu * G
    assert stop.longest_lock <= 0.1
    assert abs(rec[-1, s.S_Y]) < 0.05 and abs(math.degrees(rec[-1, s.S_PSI])) < 0.1  # straight


@pytest.mark.parametrize("mu", [1.0, 0.3])
def test_without_abs_the_wheels_lock(bmw, mu):
    vehicle, plant = bmw
    locked = full_braking(with_abs(plant, False), mu)
    assert locked.longest_lock > 1.0
    # sliding: the deceleration is the tyre's sliding friction, clearly below the ABS stop
    assert locked.mfdd < full_braking(plant, mu).mfdd


def test_split_mu_braking_yaws_towards_the_high_friction_side(bmw):
    """Left wheels on 0.8, right on 0.2 (UN R13 split-mu): the braking forces make a yaw
    moment to the left, so the open-loop car (no steering correction) turns left."""
    _, plant = bmw
    rec = full_braking(plant, 0.2, patches=split_mu_patches(high_side="left", mu_high=0.8), duration=3.0).records
    mu = rec[rec[:, s.S_T] < 1.0, s.S_MU : s.S_MU + 4]  # before the yaw carries the right wheels over
    assert np.all(mu[:, [0, 2]] == 0.8) and np.all(mu[:, [1, 3]] == 0.2)
    assert rec[-1, s.S_PSI] > math.radians(2)


def test_coast_down_matches_drag_and_rolling_resistance(any_vehicle):
    """Neutral, straight: m_eff dv/dt = -(1/2 rho c_d A v^2 + f_R m g), with
    m_eff = m + sum J_w / R_e^2 (the wheels' rotating inertia). Within 5 %."""
    vehicle, plant = any_vehicle
    p = plant.p

    def setup(act, t):
        act[:, s.CLUTCH] = 0.0

    rec, _ = run(plant, 20.0, 120 / 3.6, setup=setup)
    m_eff = p.mass + 2 * p.iw_f / p.re_f**2 + 2 * p.iw_r / p.re_r**2
    t, v = rec[:, s.S_T], rec[:, s.S_VX]
    for speed in (32.0, 30.0, 28.0):
        k = np.argmax(v <= speed)
        window = slice(k - 200, k + 200)
        measured = -np.polyfit(t[window], v[window], 1)[0]
        expected = (p.drag_factor * v[k] ** 2 + p.rolling_resistance * p.mass * G) / m_eff
        assert measured == pytest.approx(expected, rel=0.05)


def test_in_gear_coasting_adds_engine_drag(bmw):
    _, plant = bmw
    neutral, _ = run(plant, 3.0, V0, setup=lambda a, t: a.__setitem__((slice(None), s.CLUTCH), 0.0))
    in_gear, _ = run(plant, 3.0, V0)
    assert in_gear[-1, s.S_V] < neutral[-1, s.S_V] - 0.1
    assert in_gear[-1, s.S_ENGINE_TORQUE] < 0  # drag at closed throttle


def test_standstill_start_acceleration_and_stop(any_vehicle):
    """Pull away from rest at full throttle, brake to a stop and stand: no NaN, no surge
    while accelerating, and at rest the car settles within 2 s with at most one rebound
    (the release of the tyres' longitudinal deflection) instead of rocking or creeping."""
    _, plant = any_vehicle

    def setup(act, t):
        act[:, s.THROTTLE] = np.where(t < 6.0, 1.0, 0.0)
        act[:, s.P_DRIVER] = np.where(t >= 6.0, 40.0, 0.0)
        act[:, s.CLUTCH] = np.where(t < 6.0, 1.0, 0.0)

    rec, _ = run(plant, 14.0, 0.0, setup=setup)
    t, v = rec[:, s.S_T], rec[:, s.S_VX]
    accel = t < 6.0
    assert v[accel][-1] > 8.0  # it drove off
    assert np.all(np.diff(v[accel & (t > 0.05)]) > -1e-3)  # no surge back while accelerating
    first_stop = np.argmax((t > 6.0) & (v < 1e-3))
    assert first_stop > 0
    after = v[first_stop:]
    signs = np.sign(after[np.abs(after) > 1e-4])
    assert np.count_nonzero(np.diff(signs)) <= 2  # one rebound at most
    settled = t > t[first_stop] + 2.0
    assert np.abs(v[settled]).max() < 1e-3 and np.abs(rec[settled, s.S_AX]).max() < 0.01
    assert np.abs(rec[:, s.S_Y]).max() < 1e-6

"""Lateral response of the plant against the linear single-track model and limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import assert_friction_ellipse, run
from esp_cli.characteristics import max_lateral_acceleration, run_steady, single_track, understeer_gradient
from esp_cli.constants import G
from esp_cli.vehicle import signals as s


def steady_state(plant, swa, speed, mu=1.0, duration=8.0):
    """Mean of the last 0.5 s of a constant steering-wheel angle at a held speed."""
    mean, rec = run_steady(plant, swa, speed, mu, duration)
    assert np.all(np.isfinite(rec))
    assert_friction_ellipse(rec)
    return mean, rec


@pytest.mark.parametrize("kmh", [60, 100])
@pytest.mark.parametrize("ay_target", [1.0, 2.0])
def test_linear_range_matches_single_track(any_vehicle, kmh, ay_target):
    """Steady yaw-rate gain within 5 % and side slip within 0.3 deg of the single-track model."""
    vehicle, plant = any_vehicle
    st = single_track(vehicle, plant)
    v = kmh / 3.6
    delta = ay_target / (v * st.yaw_rate_gain(v))
    mean, _ = steady_state(plant, delta * vehicle.steering.ratio, v)
    speed = mean[s.S_V]
    assert abs(mean[s.S_AY]) <= 2.0 + 0.1
    assert mean[s.S_R] / delta == pytest.approx(st.yaw_rate_gain(speed), rel=0.05)
    assert math.degrees(abs(mean[s.S_BETA] - st.side_slip_gain(speed) * delta)) <= 0.3


def test_e60_understeers_like_a_saloon(bmw):
    """Passenger cars are laid out to understeer moderately: about 1-5 deg/g at the road
    wheels is the usual textbook range for the linear range (e.g. Gillespie,
    Fundamentals of Vehicle Dynamics, SAE 1992, ch. 6; quoted, not checked against a
    stored copy). Fit range a_y <= 4 m/s^2 at 100 km/h."""
    vehicle, plant = bmw
    k = understeer_gradient(vehicle, plant)
    assert 1.0 <= k <= 5.0
    # and more than the linear single-track alone: load transfer adds understeer
    assert k > math.degrees(single_track(vehicle, plant).understeer_gradient) * G


def test_maximum_lateral_acceleration_scales_with_mu(bmw):
    _, plant = bmw
    dry = max_lateral_acceleration(plant, 1.0)
    snow = max_lateral_acceleration(plant, 0.3)
    assert 0.8 * G <= dry <= 1.05 * G
    assert snow / dry == pytest.approx(0.3, rel=0.1)


@pytest.mark.parametrize("swa_deg", [20.0, 90.0])
def test_mirrored_steering_mirrors_the_response(any_vehicle, swa_deg):
    """An open-loop lane-change steer and its mirror: y, psi, r, beta opposite to 1e-9."""
    _, plant = any_vehicle
    amplitude = math.radians(swa_deg)

    def steer(sign):
        def setup(act, t):
            act[:, s.SWA] = sign * amplitude * np.sin(2 * np.pi * 0.5 * (t - 0.5)) * ((t > 0.5) & (t < 2.5))
            act[:, s.THROTTLE] = 0.1

        return setup

    left, _ = run(plant, 5.0, 100 / 3.6, setup=steer(1.0))
    right, _ = run(plant, 5.0, 100 / 3.6, setup=steer(-1.0))
    assert np.max(np.abs(left[:, s.S_Y])) > 0.5  # the input does something
    for slot in (s.S_Y, s.S_PSI, s.S_R, s.S_BETA, s.S_AY):
        np.testing.assert_allclose(right[:, slot], -left[:, slot], rtol=0, atol=1e-9)
    np.testing.assert_allclose(right[:, s.S_X], left[:, s.S_X], rtol=0, atol=1e-9)


def test_halving_the_step_moves_the_trajectory_less_than_a_centimetre(bmw):
    """Open-loop lane change at 100 km/h (one 0.5 Hz sine period of 35 deg steering-wheel
    angle, a lateral shift of about one lane): 1 ms against 0.5 ms steps."""
    _, plant = bmw

    def setup(act, t):
        act[:, s.SWA] = math.radians(35) * np.sin(2 * np.pi * 0.5 * (t - 0.5)) * ((t > 0.5) & (t < 2.5))

    coarse, _ = run(plant, 5.0, 100 / 3.6, setup=setup, dt=1e-3)
    fine, _ = run(plant, 5.0, 100 / 3.6, setup=setup, dt=5e-4, out_every=2)
    n = min(len(coarse), len(fine))
    np.testing.assert_allclose(fine[:n, s.S_T], coarse[:n, s.S_T], atol=1e-9)
    gap = np.hypot(fine[:n, s.S_X] - coarse[:n, s.S_X], fine[:n, s.S_Y] - coarse[:n, s.S_Y])
    assert 2.5 < coarse[-1, s.S_Y] < 6.0  # a lane change indeed
    assert gap.max() < 0.01

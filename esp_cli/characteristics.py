"""Standard characteristics of a plant: the numbers a vehicle-dynamics engineer checks first.

* ``understeer_gradient`` — ISO 4138 constant-speed method: steady states at stepped
  steering-wheel angles, K = d(delta_SW / i_L)/d a_y - l / v^2, fitted over a_y up to a
  limit (default 4 m/s^2, the linear range), reported in deg/g at the road wheels.
* ``max_lateral_acceleration`` — a slow steering-wheel ramp (10 deg/s) at a held speed;
  the largest 0.5 s mean of a_y.
* ``abs_stop`` — a full-pedal stop from a speed, declutched: the mean fully developed
  deceleration of UN R13-H (between 0.8 v0 and 0.1 v0), the stopping distance, the
  longest wheel lock above the ABS's switch-off speed.

All use the plant at its 1 ms step with the speed controller of :mod:`esp_cli.driver.speed`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .constants import PLANT_STEP_S as DT
from .constants import G
from .simulate import STATUS_OK, actuation_array, simulate
from .vehicle import signals as s
from .vehicle.linear import SingleTrack
from .vehicle.model import initial_state, static_cornering_stiffness

LOCKED_SLIP = -0.9  # a wheel turning at less than a tenth of its ground speed


def single_track(vehicle, plant) -> SingleTrack:
    """Linear reference from the tyre model: K_ya at static load in series with compliance steer."""
    c_f, c_r = static_cornering_stiffness(plant)
    g = vehicle.geometry
    return SingleTrack(vehicle.masses.mass, g.cg_to_front_axle, g.cg_to_rear_axle, c_f, c_r)


def run_steady(plant, swa: float, speed: float, mu: float = 1.0, duration: float = 8.0):
    """Constant steering-wheel angle (rad) at a held speed (m/s): (mean of the last 0.5 s, records)."""
    n = int(round(duration / DT))
    act = actuation_array(n)
    act[:, s.SWA] = swa
    rec, _, status = simulate(plant, initial_state(plant, speed), act, DT, mu, target_speed=speed)
    if status != STATUS_OK:
        raise RuntimeError("steady-state run diverged")
    return rec[-int(0.5 / DT) :].mean(axis=0), rec


def understeer_gradient(vehicle, plant, speed: float = 100 / 3.6, ay_max: float = 4.0) -> float:
    """ISO 4138 constant-speed understeer gradient in deg/g (road-wheel angle)."""
    st = single_track(vehicle, plant)
    ay, delta = [], []
    for target in np.arange(0.5, ay_max + 1e-9, 0.5):
        d = target / (speed * st.yaw_rate_gain(speed))
        mean, _ = run_steady(plant, d * vehicle.steering.ratio, speed, duration=6.0)
        ay.append(mean[s.S_AY])
        delta.append(d)
        held = mean[s.S_V]
    slope = np.polyfit(ay, delta, 1)[0]
    return math.degrees(slope - vehicle.geometry.wheelbase / held**2) * G


def max_lateral_acceleration(plant, mu: float = 1.0, speed: float = 80 / 3.6) -> float:
    """Largest 0.5 s mean a_y (m/s^2) in a 10 deg/s steering-wheel ramp at a held speed."""
    n = int(round(30.0 / DT))
    act = actuation_array(n)
    act[:, s.SWA] = np.radians(np.minimum(10.0 * np.arange(n) * DT, 300.0))
    rec, _, _ = simulate(plant, initial_state(plant, speed), act, DT, mu, target_speed=speed)
    window = int(0.5 / DT)
    return float(np.convolve(rec[:, s.S_AY], np.ones(window) / window, mode="valid").max())


@dataclass(frozen=True)
class Stop:
    mfdd: float  # m/s^2
    distance: float  # m, from the pedal
    longest_lock: float  # s, any wheel, while faster than the ABS switch-off speed
    records: np.ndarray


def abs_stop(
    plant,
    mu: float,
    speed: float = 100 / 3.6,
    patches=None,
    duration: float = 15.0,
    pedal_bar: float = 150.0,
    lock_speed: float = 5 / 3.6,
) -> Stop:
    """Full-pedal straight stop from ``speed``, declutched, pedal at 0.5 s."""
    n = int(round(duration / DT))
    act = actuation_array(n)
    t = np.arange(n) * DT
    act[:, s.P_DRIVER] = np.where(t >= 0.5, pedal_bar, 0.0)
    act[:, s.CLUTCH] = 0.0
    rec, _, status = simulate(plant, initial_state(plant, speed), act, DT, mu, patches)
    if status != STATUS_OK:
        raise RuntimeError("braking run diverged")
    v = rec[:, s.S_V]
    travelled = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * DT)])
    b, e = np.argmax(v <= 0.8 * speed), np.argmax(v <= 0.1 * speed)
    mfdd = (v[b] ** 2 - v[e] ** 2) / (2 * (travelled[e] - travelled[b])) if e > b else float("nan")
    pedal = int(0.5 / DT)
    stopped = np.argmax(v[pedal:] < 0.01) + pedal
    locked = (rec[:, s.S_SLIP : s.S_SLIP + 4] < LOCKED_SLIP) & (v[:, None] > lock_speed)
    longest = 0
    for wheel in locked.T:
        run_length = 0
        for flag in wheel:
            run_length = run_length + 1 if flag else 0
            longest = max(longest, run_length)
    return Stop(mfdd, travelled[stopped] - travelled[pedal], longest * DT, rec)

"""What ``esp run`` does until the maneuver runner lands: the plant's characteristics.

For one vehicle, at a 1 ms plant step: the ISO 4138 understeer gradient, the largest
steady lateral acceleration on mu = 1 and 0.3, a full ABS stop from 100 km/h on both,
and the response to an open-loop single-sine lane change (35 deg, 0.5 Hz) at 100 km/h.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .characteristics import abs_stop, max_lateral_acceleration, single_track, understeer_gradient
from .constants import PLANT_STEP_S as DT
from .constants import G
from .simulate import STATUS_OK, actuation_array, simulate
from .vehicle import signals as s
from .vehicle.model import initial_state, load_vehicle


def sine_steer(n_steps: int, dt: float, amplitude: float, frequency: float, start: float) -> np.ndarray:
    """Steering-wheel angle (rad) of one sine period starting at ``start`` seconds."""
    t = np.arange(n_steps) * dt - start
    swa = amplitude * np.sin(2 * math.pi * frequency * t)
    swa[(t < 0) | (t > 1 / frequency)] = 0.0
    return swa


def run_demo(vehicle_file: Path) -> list[str]:
    vehicle, plant = load_vehicle(vehicle_file)
    st = single_track(vehicle, plant)
    rows = [
        ("vehicle", f"{vehicle.name} ({vehicle_file.name})"),
        ("linear single-track: v_ch", f"{st.characteristic_speed * 3.6:.0f} km/h"),
        ("understeer gradient, ISO 4138, 100 km/h, a_y <= 4 m/s^2", f"{understeer_gradient(vehicle, plant):.2f} deg/g"),
    ]
    for mu in (1.0, 0.3):
        rows.append((f"max steady a_y, mu = {mu}", f"{max_lateral_acceleration(plant, mu) / G:.3f} g"))
    for mu in (1.0, 0.3):
        stop = abs_stop(plant, mu)
        rows.append(
            (
                f"ABS stop from 100 km/h, mu = {mu}",
                f"MFDD {stop.mfdd:.2f} m/s^2 ({stop.mfdd / (mu * G):.2f} mu g), {stop.distance:.1f} m, "
                f"longest lock {stop.longest_lock * 1e3:.0f} ms",
            )
        )
    n = int(6.0 / DT)
    act = actuation_array(n)
    act[:, s.SWA] = sine_steer(n, DT, math.radians(35), 0.5, 0.5)
    rec, _, status = simulate(plant, initial_state(plant, 100 / 3.6), act, DT)
    rows.append(
        (
            "sine steer 35 deg, 0.5 Hz, 100 km/h",
            f"max |a_y| {np.max(np.abs(rec[:, s.S_AY])):.2f} m/s^2, max |r| "
            f"{math.degrees(np.max(np.abs(rec[:, s.S_R]))):.1f} deg/s, max |beta| "
            f"{math.degrees(np.max(np.abs(rec[:, s.S_BETA]))):.2f} deg, offset {rec[-1, s.S_Y]:.2f} m, "
            f"{'ok' if status == STATUS_OK else 'diverged'}",
        )
    )
    width = max(len(k) for k, _ in rows)
    return [f"{k:<{width}}  {v}" for k, v in rows]

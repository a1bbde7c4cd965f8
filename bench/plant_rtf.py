"""Real-time factor of the plant: a 10 s open-loop run at a 1 ms step.

Prints the median of several timed runs after a warm-up (compilation excluded), the
spread, and a line about the machine. Run: ``python bench/plant_rtf.py [--runs N]``.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import time

import numpy as np
from numba import njit

from esp_cli.bundled import resolve_vehicle
from esp_cli.demo import sine_steer
from esp_cli.simulate import actuation_array, simulate
from esp_cli.vehicle import signals as s
from esp_cli.vehicle.model import initial_state, load_vehicle


@njit(cache=True)
def _bicycle(swa, dt, v, m, jz, lf, lr, cf, cr, ratio):
    """Baseline: the linear single-track model, explicit Euler, same step and input."""
    vy = r = x = y = psi = 0.0
    for k in range(swa.shape[0]):
        delta = swa[k] / ratio
        af = delta - (vy + lf * r) / v
        ar = -(vy - lr * r) / v
        fy_f, fy_r = cf * af, cr * ar
        vy += dt * ((fy_f + fy_r) / m - r * v)
        r += dt * (lf * fy_f - lr * fy_r) / jz
        psi += dt * r
        x += dt * (v * math.cos(psi) - vy * math.sin(psi))
        y += dt * (v * math.sin(psi) + vy * math.cos(psi))
    return x, y


def _median_wall(fn, runs):
    walls = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        walls.append(time.perf_counter() - t0)
    return statistics.median(walls), min(walls), max(walls)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=7)
    parser.add_argument("--vehicle", default="bmw_530i_e60")
    args = parser.parse_args()

    _, plant = load_vehicle(resolve_vehicle(args.vehicle))
    dt, duration = 1e-3, 10.0
    n = int(round(duration / dt))
    act = actuation_array(n)
    act[:, s.SWA] = sine_steer(n, dt, math.radians(90), 0.5, 1.0)  # a lane-change-like input
    act[:, s.THROTTLE] = 0.2
    x0 = initial_state(plant, 100 / 3.6)

    t0 = time.perf_counter()
    simulate(plant, x0, act, dt, out_every=10)  # warm-up: compilation or cache load
    warm = time.perf_counter() - t0

    vehicle_figures = (plant.p.mass, plant.p.yaw_inertia, plant.p.lf, plant.p.lr, 1.0e5, 1.1e5, plant.p.steer_ratio)
    baseline = lambda: _bicycle(act[:, s.SWA].copy(), dt, 100 / 3.6, *vehicle_figures)  # noqa: E731
    baseline()  # compile
    med, lo, hi = _median_wall(lambda: simulate(plant, x0, act, dt, out_every=10), args.runs)
    base_med, _, _ = _median_wall(baseline, args.runs)
    print(
        f"machine: {platform.machine()} {platform.processor() or ''} {os.cpu_count()} cores, "
        f"python {platform.python_version()}, numpy {np.__version__}, load average {os.getloadavg()[0]:.1f}"
    )
    print(f"warm-up (compile or cache load): {warm:.2f} s")
    print(
        f"plant 10 s open loop at 1 ms, {args.runs} runs: median wall {med * 1e3:.2f} ms "
        f"(min {lo * 1e3:.2f}, max {hi * 1e3:.2f})"
    )
    print(
        f"baseline (compiled linear single-track, same input): median wall {base_med * 1e3:.3f} ms; "
        f"plant / baseline = {med / base_med:.0f}x"
    )
    print(f"real-time factor (median): {duration / med:.0f}  [target >= 1000]")


if __name__ == "__main__":
    main()

"""Wall time of a full desired-value table (18 speeds x 76 angles from 0 to 720 deg, mirrored to 151) for one vehicle.

Median of several runs after a warm-up (one-off compilation excluded), on all cores and,
as the in-run baseline, on one worker. Run: ``python bench/calibrate_time.py [--runs N]``.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import numpy as np

from esp_cli.bundled import resolve_vehicle
from esp_cli.calibration import DEFAULT_SPEEDS_KMH, default_swa_grid_deg, sweep_all
from esp_cli.vehicle.model import load_vehicle


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--vehicle", default="bmw_530i_e60")
    args = parser.parse_args()
    _, plant = load_vehicle(resolve_vehicle(args.vehicle))
    speeds = np.array(DEFAULT_SPEEDS_KMH, float) / 3.6
    grid = np.radians(default_swa_grid_deg())

    t0 = time.perf_counter()
    sweep_all(plant, speeds[:2], grid[:5])  # warm-up: compile or load the cache
    warm = time.perf_counter() - t0

    def timed(workers):
        walls = []
        for _ in range(args.runs):
            t0 = time.perf_counter()
            sweep_all(plant, speeds, grid, workers=workers)
            walls.append(time.perf_counter() - t0)
        return statistics.median(walls), walls

    all_cores, walls = timed(None)
    one, _ = timed(1)
    cells = speeds.size * grid.size
    print(
        f"machine: {platform.machine()} {os.cpu_count()} cores, python {platform.python_version()}, "
        f"load average {os.getloadavg()[0]:.1f}"
    )
    print(f"warm-up (compile or cache load): {warm:.2f} s")
    print(f"table {speeds.size} speeds x {grid.size} angles (mirrored to {2 * grid.size - 1}), {args.runs} runs")
    print(f"all cores: median {all_cores:.2f} s (runs {', '.join(f'{w:.2f}' for w in walls)})  [target <= 10 s]")
    print(
        f"one worker (baseline): median {one:.2f} s; speed-up {one / all_cores:.2f}x; {cells / all_cores:.0f} cells/s"
    )


if __name__ == "__main__":
    main()

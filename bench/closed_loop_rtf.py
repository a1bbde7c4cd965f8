"""Real-time factor of closed-loop runs: plant at 1 ms, preview driver, ESP at 5 ms.

The ISO 3888-1 lane change at 100 km/h (about 13.5 s simulated) with each ESP variant;
median of several runs after a warm-up (the controller is built once, outside the timing:
reading the redesign's table is set-up, not stepping), and the same run without ESP as the
in-run baseline. Run: ``python bench/closed_loop_rtf.py [--runs N]``.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import numpy as np

from esp_cli import suites
from esp_cli.bundled import bundled_dir, resolve_vehicle
from esp_cli.constants import PLANT_STEP_S
from esp_cli.esp.controller import N_CTRL_OUT
from esp_cli.maneuvers.types import lane_change
from esp_cli.simulate import no_esp
from esp_cli.suites.execute import build_controller, driver_params, simulate_setup
from esp_cli.vehicle.model import load_vehicle


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    vehicle_file = resolve_vehicle("bmw_530i_e60")
    vehicle, plant = load_vehicle(vehicle_file)
    maneuver = suites.load_maneuver(bundled_dir("maneuvers") / "iso3888_1_100kmh.yaml")
    print(f"machine: {platform.machine()} {os.cpu_count()} cores, python {platform.python_version()}")
    baseline = None
    for variant in ("none", "direct", "duisburg", "improved", "redesigned"):
        spec = suites.RunSpec(vehicle_file, maneuver, None, variant)
        setup = lane_change.setup(maneuver, vehicle, plant)
        driver = driver_params(spec, vehicle, plant)
        rows = setup.actuation.shape[0] // 10 + 1
        simulated = setup.actuation.shape[0] * PLANT_STEP_S

        # built once, outside the timing (reading the redesign's table is set-up, not stepping)
        template = (
            no_esp(rows)
            if variant == "none"
            else build_controller(spec, vehicle, plant)[0]._replace(records=np.full((rows, N_CTRL_OUT), np.nan))
        )

        def once(setup=setup, driver=driver, template=template):
            esp = template._replace(state=template.state.copy(), records=template.records.copy())
            simulate_setup(plant, setup, 1.0, driver, 10, esp)

        once()  # warm-up: compilation or cache load
        walls = []
        for _ in range(args.runs):
            t0 = time.perf_counter()
            once()
            walls.append(time.perf_counter() - t0)
        med = statistics.median(walls)
        baseline = baseline or med
        print(
            f"{variant:<11} {simulated:.1f} s simulated: median wall {med * 1e3:.1f} ms, "
            f"real-time factor {simulated / med:.0f}, {med / baseline:.2f}x the no-ESP run  [target >= 1000]"
        )


if __name__ == "__main__":
    main()

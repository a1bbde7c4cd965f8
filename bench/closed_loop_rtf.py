"""Real-time factor of closed-loop runs: plant at 1 ms, preview driver, ESP at 5 ms.

The ISO 3888-1 lane change at 100 km/h (about 13.5 s simulated) with each ESP variant, each on
the plant's record (``ideal``) and on the car's sensors through its estimator (``estimated``:
sensor models, estimator and plausibility monitor every sample); median of several runs after a
warm-up (the controller is built once, outside the timing: reading the redesign's table is set-up,
not stepping; the noise draws are made per run, inside it), and the same run without ESP as the
in-run baseline. Targets: real-time factor >= 1000 (ideal), >= 1200 (estimated).
Run: ``python bench/closed_loop_rtf.py [--runs N]``.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

from esp_cli import suites
from esp_cli.bundled import bundled_dir, resolve_vehicle
from esp_cli.constants import PLANT_STEP_S
from esp_cli.maneuvers.types import lane_change
from esp_cli.simulate import fresh, no_esp
from esp_cli.suites.execute import build_controller, driver_params, simulate_setup
from esp_cli.vehicle.model import load_vehicle


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    vehicle_file = resolve_vehicle("bmw_530i_e60")
    vehicle, plant = load_vehicle(vehicle_file)
    maneuver = suites.load_maneuver(bundled_dir("maneuvers") / "iso3888_1_100kmh.yaml")
    print(
        f"machine: {platform.machine()} {os.cpu_count()} cores, python {platform.python_version()}, "
        f"load average {os.getloadavg()[0]:.1f}"
    )
    baseline = None
    cases = [("none", None)] + [(v, sig) for v in ("direct", "duisburg", "improved", "redesigned")
                                for sig in ("ideal", "estimated")]  # fmt: skip
    for variant, signals in cases:
        overrides = (("signals", signals),) if signals else ()
        spec = suites.RunSpec(vehicle_file, maneuver, None, variant, esp_overrides=overrides)
        setup = lane_change.setup(maneuver, vehicle, plant)
        driver = driver_params(spec, vehicle, plant)
        rows = setup.actuation.shape[0] // 10 + 1
        simulated = setup.actuation.shape[0] * PLANT_STEP_S

        # built once, outside the timing (reading the redesign's table is set-up, not stepping)
        template = None if variant == "none" else build_controller(spec, vehicle, plant, vehicle)[0]

        def once(setup=setup, driver=driver, template=template, rows=rows):
            if template is None:
                esp = no_esp(rows)
            else:
                esp = fresh(template, rows, setup.actuation.shape[0] // template.every + 1, 0, None)
            simulate_setup(plant, setup, 1.0, driver, 10, esp)

        once()  # warm-up: compilation or cache load
        walls = []
        for _ in range(args.runs):
            t0 = time.perf_counter()
            once()
            walls.append(time.perf_counter() - t0)
        med = statistics.median(walls)
        baseline = baseline or med
        target = 1200 if signals == "estimated" else 1000
        print(
            f"{variant:<11} {signals or '':<9} {simulated:.1f} s simulated: median wall {med * 1e3:.1f} ms, "
            f"real-time factor {simulated / med:.0f}, {med / baseline:.2f}x the no-ESP run  [target >= {target}]"
        )


if __name__ == "__main__":
    main()

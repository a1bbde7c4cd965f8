"""Overhead of closing the loop through the FMUs (esp export-fmu) against the in-process loop.

The ISO 3888-1 lane change at 100 km/h on the BMW (13.5 s simulated, 13 520 plant steps of 1 ms,
the ESP every 5 ms), three ways, median wall time of several runs after a warm-up:

* in-process: the compiled step loop (esp_cli.simulate.run_loop through the runner's
  simulate_setup), every 10th record kept, as ``esp run`` does;
* Python-stepped: the FMUs' own models (esp_cli.fmu.models) stepped from a Python loop with the
  driver in Python, one plant step per call, no FMI: what the FMI shell costs on top of it;
* FMI: the plant FMU and the ESP FMU coupled by fmpy (esp_cli.fmu.cosim.couple, nothing
  recorded but the controller's outputs), the driver in Python.

Also: the time to build each FMU (esp export-fmu without the command line).
Run: ``python bench/fmu_overhead.py [--runs N]`` (needs the ``fmu`` extra).
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

from esp_cli import contract as rec
from esp_cli import suites
from esp_cli.bundled import bundled_dir, resolve_vehicle
from esp_cli.constants import PLANT_STEP_S
from esp_cli.driver.path import preview_steer
from esp_cli.driver.speed import speed_control
from esp_cli.fmu.cosim import couple
from esp_cli.fmu.export import export_esp, export_plant
from esp_cli.fmu.models import EspModel, PlantModel
from esp_cli.maneuvers.types import lane_change
from esp_cli.simulate import fresh
from esp_cli.suites.execute import build_controller, driver_params, simulate_setup
from esp_cli.vehicle import signals as s
from esp_cli.vehicle.model import load_vehicle


def python_stepped(vehicle_file: Path, variant: str, signals: str, setup, driver) -> None:
    """The lane change with the FMUs' models stepped from Python (no FMI), as esp_cli.fmu.cosim does."""
    table = vehicle_file.with_name(f"{vehicle_file.stem}.table.parquet")
    esp = EspModel(vehicle_file, table, variant, signals)
    esp.configure({})
    esp.reset()
    plant = PlantModel(vehicle_file)
    act = setup.actuation[0].copy()
    plant.start(setup.state0[s.VX], setup.state0[s.X], 0.0, 0.0, 1.0, 0, esp.sample_time, act)
    held = esp.act.copy()
    swa, integral = float(setup.actuation[0, s.SWA]), 0.0
    for k in range(setup.actuation.shape[0]):
        act[:] = setup.actuation[k]
        st = plant.state
        v = math.sqrt(st[s.VX] * st[s.VX] + st[s.VY] * st[s.VY])
        act[s.THROTTLE], act[s.P_DRIVER], integral = speed_control(setup.target_speed[k], v, integral, PLANT_STEP_S)
        swa = preview_steer(st[s.X], st[s.Y], st[s.PSI], v, swa, setup.path_x, setup.path_y, driver, PLANT_STEP_S)
        act[s.SWA] = swa
        act[rec.P_ESP : rec.P_ESP + 4] = held[rec.P_ESP : rec.P_ESP + 4]
        act[rec.TORQUE_LIMIT] = min(act[rec.TORQUE_LIMIT], held[rec.TORQUE_LIMIT])
        act[rec.M_EXT] += held[rec.M_EXT]
        plant.step(act, 1, 1.0)
        if (k + 1) % esp.every == 0:
            if signals == "ideal":
                esp.sensor[:] = plant.sensor
            else:
                esp.meas[:] = plant.measured
            esp.sample()
            esp.commit()
            held[:] = esp.act


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=3)
    args = parser.parse_args()
    vehicle_file = resolve_vehicle("bmw_530i_e60")
    vehicle, plant = load_vehicle(vehicle_file)
    maneuver = suites.load_maneuver(bundled_dir("maneuvers") / "iso3888_1_100kmh.yaml")
    print(
        f"machine: {platform.machine()} {os.cpu_count()} cores, python {platform.python_version()}, "
        f"load average {os.getloadavg()[0]:.1f}"
    )
    folder = Path(tempfile.mkdtemp(prefix="fmu_bench_"))
    t0 = time.perf_counter()
    plant_fmu = export_plant(str(vehicle_file), folder / "plant.fmu")[0]
    print(f"build: plant FMU {time.perf_counter() - t0:.2f} s, {plant_fmu.stat().st_size / 1e3:.0f} kB")
    for variant, signals in (("redesigned", "ideal"), ("redesigned", "estimated"), ("direct", "ideal")):
        t0 = time.perf_counter()
        esp_fmu = export_esp(str(vehicle_file), variant, folder / f"esp_{variant}_{signals}.fmu", signals)[0]
        build = time.perf_counter() - t0
        spec = suites.RunSpec(vehicle_file, maneuver, None, variant, esp_overrides=(("signals", signals),))
        setup = lane_change.setup(maneuver, vehicle, plant)
        driver = driver_params(spec, vehicle, plant)
        n = setup.actuation.shape[0]
        template = build_controller(spec, vehicle, plant, vehicle)[0]

        def in_process(setup=setup, driver=driver, template=template, n=n):
            esp = fresh(template, n // 10 + 1, n // template.every + 1, maneuver.sensor_seed)
            simulate_setup(plant, setup, 1.0, driver, 10, esp)

        def stepped(variant=variant, signals=signals, setup=setup, driver=driver):
            python_stepped(vehicle_file, variant, signals, setup, driver)

        def fmi(esp_fmu=esp_fmu, setup=setup, driver=driver):
            return couple(plant_fmu, esp_fmu, setup, driver, 1.0, maneuver.sensor_seed, record=False).seconds

        times = {}
        for name, run in (("in-process", in_process), ("Python-stepped", stepped), ("FMI", fmi)):
            run()  # warm-up: compilation or cache load, the FMU's first import
            walls = []
            for _ in range(args.runs):
                tic = time.perf_counter()
                inner = run()
                walls.append(inner if name == "FMI" else time.perf_counter() - tic)  # FMI: the loop alone
            times[name] = statistics.median(walls)
        base = times["in-process"]
        per = {k: v / n * 1e6 for k, v in times.items()}
        stepped_s, fmi_s = times["Python-stepped"], times["FMI"]
        print(
            f"{variant:<10} {signals:<9} build {build:.2f} s, {esp_fmu.stat().st_size / 1e3:.0f} kB"
            f" | in-process {base * 1e3:.1f} ms ({per['in-process']:.1f} us/step)"
            f" | Python-stepped {stepped_s:.2f} s ({per['Python-stepped']:.0f} us/step, {stepped_s / base:.0f}x)"
            f" | FMI {fmi_s:.2f} s ({per['FMI']:.0f} us/step, {fmi_s / base:.0f}x;"
            f" real-time factor {n * PLANT_STEP_S / fmi_s:.1f})"
        )


if __name__ == "__main__":
    main()

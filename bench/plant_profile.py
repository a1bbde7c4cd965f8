"""Where the plant's step spends its time: each stage timed on its own, over the states of a real run.

A 10 s open-loop run at 1 ms (the input of ``bench/plant_rtf.py``: a 90 deg, 0.5 Hz sine steer at
100 km/h, 20 % throttle; then the same with a 60 bar brake pedal from 5 s, so that the ABS
regulates) is stepped once through :func:`plant_step` and every step's state and actuation are
kept. Each stage is then called over those recorded states in its own compiled loop, with the
product's fast-math flags, and timed (median of ``--runs``), per plant step:

======================  ====================================================================
stage                   what is called per step
======================  ====================================================================
tyre (Magic Formula)    :func:`.tyre.mf_forces` four times, at the step's loads, slips, mu
contact                 :func:`.plant.contact` for the four wheels (toe, slip velocities,
                        relaxation, the Magic Formula, damping, ellipse), with body state,
                        steering and loads
ABS and brakes          :func:`.plant.abs_reference_stage` and :func:`.plant.brakes` x 4
powertrain and wheels   :func:`.plant.powertrain` and :func:`.plant.wheels`
whole step              :func:`.plant.plant_step` itself, stepping on (not from recordings), with
                        every pure output published on every step (the step loop publishes them
                        only on its record and controller steps)
======================  ====================================================================

Stages timed apart run without the data dependencies that chain them inside a step (the
processor overlaps independent calls), so their sum can fall short of the whole step; the
difference is printed as "rest" (chassis, integration and the record's writes, less what the
processor overlaps between stages and the stage loops' own overhead). Every output of a stage is
summed into the loop's result, so that none of it is optimised away. The last line sets the step
against the 3000x real-time target of the speed issue (333 ns per 1 ms step for the plant, driver,
sensors and ESP together).
Run: ``python bench/plant_profile.py [--runs N]``.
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
from esp_cli.jit import FASTMATH
from esp_cli.simulate import actuation_array
from esp_cli.vehicle import plant as pl
from esp_cli.vehicle import signals as s
from esp_cli.vehicle.model import initial_state, load_vehicle
from esp_cli.vehicle.tyre import mf_forces

_OPTIONS = {"fastmath": FASTMATH, "error_model": "numpy"}  # the product's (esp_cli.jit)
DT = 1e-3


@njit(**_OPTIONS)
def _record(state, act, plant, patches, sensor, states):
    """Step through ``act``; states[k] = the state before step k."""
    for k in range(act.shape[0]):
        states[k] = state
        pl.plant_step(state, act[k], plant, 1.0, patches, DT, sensor, True)


@njit(**_OPTIONS)
def _whole_step(state, act, plant, patches, sensor):
    for k in range(act.shape[0]):
        pl.plant_step(state, act[k], plant, 1.0, patches, DT, sensor, True)
    return state[s.VX]


@njit(**_OPTIONS)
def _tyres(states, plant):
    acc = 0.0
    p = plant.p
    for k in range(states.shape[0]):
        st = states[k]
        body = pl.body_state(st)
        load = pl.loads(body, st, p)
        for i in range(4):
            side = 1.0 if i % 2 == 0 else -1.0
            # each axle's coefficients passed straight from the plant tuple, as contact() does (a
            # conditional expression choosing the tuple copies all of it: that cost more than the formula)
            if i < 2:
                f = mf_forces(
                    plant.tyre_f, load.fz[i], st[s.KAPPA + i], st[s.ALPHA + i], 1.0 / p.mu_nominal_f, side, False
                )
            else:
                f = mf_forces(
                    plant.tyre_r, load.fz[i], st[s.KAPPA + i], st[s.ALPHA + i], 1.0 / p.mu_nominal_r, side, False
                )
            acc += f.fx + f.fy + f.dx + f.dy + f.kappa_lin + f.alpha_lin  # every output: nothing optimised away
    return acc


@njit(**_OPTIONS)
def _loads_only(states, plant):
    acc = 0.0
    p = plant.p
    for k in range(states.shape[0]):
        st = states[k]
        body = pl.body_state(st)
        load = pl.loads(body, st, p)
        for i in range(4):
            acc += load.fz[i] + st[s.KAPPA + i] + st[s.ALPHA + i]
    return acc


@njit(**_OPTIONS)
def _contact(states, act, plant, patches):
    acc = 0.0
    p = plant.p
    for k in range(states.shape[0]):
        st = states[k]
        body = pl.body_state(st)
        steer = pl.steering(act[k], p)
        load = pl.loads(body, st, p)
        for i in range(4):
            t = pl.contact(body, st, i, steer, load.fz[i], plant, 1.0, patches, DT, True)
            acc += t.delta + t.mu + t.speed + t.vsx + t.slip + t.kappa + t.alpha + t.fx + t.fy
            acc += t.fx_peak + t.fy_peak + t.fx_body + t.fy_body + t.mz + t.align
    return acc


@njit(**_OPTIONS)
def _brakes(states, act, plant):
    acc = 0.0
    for k in range(states.shape[0]):
        st = states[k]
        ref = pl.abs_reference_stage(st, act[k], plant.p, DT)
        acc += ref.speed + ref.decel
        for i in range(4):
            b = pl.brakes(st, act[k], i, ref, plant, DT)
            acc += b.mode + b.ceiling + b.pressure + b.target + b.p_lock + b.torque_max + b.mark + b.timer
            acc += b.slip + b.wheel_decel + b.v_wheel
    return acc


@njit(**_OPTIONS)
def _drive(states, act, plant, sensors):
    acc = 0.0
    p = plant.p
    d0 = 0 if p.driven_front > 0.5 else 2
    for k in range(states.shape[0]):
        st = states[k]
        a = act[k]
        power = pl.powertrain(
            int(st[s.GEAR]), st[s.OMEGA + d0], st[s.OMEGA + d0 + 1], a[s.THROTTLE], a[s.CLUTCH], a[s.TORQUE_LIMIT],
            plant,
        )  # fmt: skip
        spin = pl.wheels(st, sensors[k], power, p, DT)
        acc += spin.omega_fl + spin.omega_fr + spin.omega_rl + spin.omega_rr + power.gear
    return acc


def _median_ns(fn, steps: int, runs: int) -> float:
    fn()  # compile
    walls = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        walls.append(time.perf_counter() - t0)
    return statistics.median(walls) / steps * 1e9


def _profile(plant, act, runs: int) -> dict[str, float]:
    n = act.shape[0]
    x0 = initial_state(plant, 100 / 3.6)
    patches = np.zeros((0, 5))
    states = np.empty((n, s.N_STATE))
    sensor = np.zeros(s.N_SENSOR)
    _record(x0.copy(), act, plant, patches, sensor, states)
    # the wheels stage reads loads, forces and pressures of t from the record: re-create it per step
    sensors = np.zeros((n, s.N_SENSOR))
    _record_sensors(x0.copy(), act, plant, patches, sensors)
    return {
        "tyre (Magic Formula) x 4": _median_ns(lambda: _tyres(states, plant), n, runs),
        "  of which loads, reads": _median_ns(lambda: _loads_only(states, plant), n, runs),
        "contact x 4 (with the tyre)": _median_ns(lambda: _contact(states, act, plant, patches), n, runs),
        "ABS reference + brakes x 4": _median_ns(lambda: _brakes(states, act, plant), n, runs),
        "powertrain + wheels": _median_ns(lambda: _drive(states, act, plant, sensors), n, runs),
        "whole step": _median_ns(lambda: _whole_step(x0.copy(), act, plant, patches, sensor), n, runs),
    }


@njit(**_OPTIONS)
def _record_sensors(state, act, plant, patches, sensors):
    for k in range(act.shape[0]):
        pl.plant_step(state, act[k], plant, 1.0, patches, DT, sensors[k], True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=7)
    parser.add_argument("--vehicle", default="bmw_530i_e60")
    args = parser.parse_args()
    _, plant = load_vehicle(resolve_vehicle(args.vehicle))
    n = int(round(10.0 / DT))
    steer = actuation_array(n)
    steer[:, s.SWA] = sine_steer(n, DT, math.radians(90), 0.5, 1.0)
    steer[:, s.THROTTLE] = 0.2
    braking = steer.copy()
    braking[n // 2 :, s.THROTTLE] = 0.0
    braking[n // 2 :, s.P_DRIVER] = 60.0
    print(
        f"machine: {platform.machine()} {os.cpu_count()} cores, python {platform.python_version()}, "
        f"load average {os.getloadavg()[0]:.1f}; {args.vehicle}, medians of {args.runs}, ns per 1 ms plant step"
    )
    cases = {"sine steer, 20 % throttle": steer, "the same, 60 bar brake from 5 s (ABS)": braking}
    results = {name: _profile(plant, act, args.runs) for name, act in cases.items()}
    names = list(next(iter(results.values())))
    print(f"  {'stage':30s}" + "".join(f"{c[:34]:>38s}" for c in cases))
    for stage in names:
        cells = []
        for r in results.values():
            share = 100 * r[stage] / r["whole step"]
            cells.append(f"{r[stage]:8.0f} ns {share:5.1f} %" if stage != "whole step" else f"{r[stage]:8.0f} ns")
        print(f"  {stage:30s}" + "".join(f"{c:>38s}" for c in cells))
    for name, r in results.items():
        parts = r["contact x 4 (with the tyre)"] + r["ABS reference + brakes x 4"] + r["powertrain + wheels"]
        print(
            f"{name}: rest (chassis, integration, record, less the overlap of the stages timed apart) "
            f"{r['whole step'] - parts:.0f} ns; plant alone at {1e6 / r['whole step']:.0f}x real time"
        )
    print(
        "3000x real time closed loop = 333 ns per 1 ms step for plant, driver, sensors and ESP together: "
        f"{333 / results[next(iter(cases))]['tyre (Magic Formula) x 4']:.2f} of the four tyre evaluations alone"
    )


if __name__ == "__main__":
    main()

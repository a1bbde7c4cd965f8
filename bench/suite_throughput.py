"""Suite throughput: runs per second of a 100-run suite on 1 and on N worker processes.

The suite is the ISO 3888-1 lane change on the BMW over 5 road frictions x 5 entry speeds
x 4 variants (none, direct, duisburg, redesigned): 100 closed-loop runs of 13.5-21 s
simulated each, written to a fresh store every time. A timing is the whole ``esp run``
path in this process (plan, start of the workers, simulation, metrics, Parquet writes),
after one warm-up run that loads the compiled step loop; 1-core and N-core timings
alternate so that the machine's load falls on both, and each rep first measures the
machine's own N-process speed-up on a pure CPU loop: on a shared machine the suite's
speed-up is read against it (the reps where the cores were free are summarised apart). Target: N = 2 gives >= 1.8 x the
1-core figure.

Each rep also times the pure simulation of the same 100 runs in this process: the compiled
step loop alone (:func:`esp_cli.suites.execute.simulate_setup`) on the very setups, drivers
and fresh controller states the suite simulated (captured during the warm-up, copied before
the timing), without metrics or store; the suite's 1-process throughput is printed as a
share of it (target >= 85 %). Run: ``python bench/suite_throughput.py [--runs N] [--jobs N]``.
"""

from __future__ import annotations

import argparse
import copy
import importlib
import os
import platform
import shutil
import statistics
import tempfile
import threading
import time
from pathlib import Path

import yaml

from esp_cli import suites

SUITE = {
    "name": "throughput",
    "maneuvers": ["iso3888_1_100kmh"],
    "vehicles": ["bmw_530i_e60"],
    "variants": ["none", "direct", "duisburg", "redesigned"],
    "mu": [0.6, 0.7, 0.8, 0.9, 1.0],
    "speed": ["60 km/h", "70 km/h", "80 km/h", "90 km/h", "100 km/h"],
}


def timed(suite: Path, folder: Path, jobs: int) -> tuple[float, int, float]:
    """Wall seconds, runs, and this process's CPU seconds (all of the work with ``jobs=1``)."""
    shutil.rmtree(folder, ignore_errors=True)
    t0, c0 = time.perf_counter(), time.process_time()
    lines = suites.run_target(suite, None, None, folder, False, jobs=jobs)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    count = int(lines[0].split(" runs")[0])
    return wall, count, cpu


def captured_simulations(suite: Path, folder: Path) -> list[tuple]:
    """Run the suite once (the warm-up) and keep the arguments of every simulation it made: the
    plant, setup, road friction, driver, output stride and the controller state as it was before
    the run (a deep copy: the loop writes into it)."""
    execute = importlib.import_module("esp_cli.suites.execute")
    original = execute.simulate_setup
    calls: list[tuple] = []

    def capture(plant, setup, mu, driver, out_every, esp=None):
        if threading.current_thread().name != "esp-warm-up":  # the step loop's load: no run
            calls.append((plant, copy.deepcopy(setup), mu, driver, out_every, copy.deepcopy(esp)))
        return original(plant, setup, mu, driver, out_every, esp)

    execute.simulate_setup = capture
    try:
        timed(suite, folder, 1)
    finally:
        execute.simulate_setup = original
    return calls


def pure_simulation(calls: list[tuple]) -> tuple[float, float]:
    """Wall and CPU seconds the compiled step loop takes for ``calls`` (each on a fresh copy of its
    captured setup and controller state, the copies made before the clock starts)."""
    from esp_cli.suites.execute import simulate_setup

    fresh = [(p, copy.deepcopy(su), mu, d, k, copy.deepcopy(e)) for p, su, mu, d, k, e in calls]
    t0, c0 = time.perf_counter(), time.process_time()
    for plant, setup, mu, driver, out_every, esp in fresh:
        simulate_setup(plant, setup, mu, driver, out_every, esp)
    return time.perf_counter() - t0, time.process_time() - c0


def _burn(n: int) -> int:
    total = 0
    for i in range(n):
        total += i * i % 7
    return total


def machine_speedup(jobs: int, n: int = 4_000_000) -> float:
    """The machine's own parallel capacity now: a pure-Python CPU loop, ``jobs`` copies in
    one process against ``jobs`` processes (no I/O, nothing shared). On a machine shared with
    other work this falls below ``jobs``, and the suite's speed-up cannot beat it."""
    import multiprocessing

    t0 = time.perf_counter()
    for _ in range(jobs):
        _burn(n)
    serial = time.perf_counter() - t0
    with multiprocessing.get_context("fork").Pool(jobs) as pool:
        t0 = time.perf_counter()
        pool.map(_burn, [n] * jobs)
        parallel = time.perf_counter() - t0
    return serial / parallel


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 2)
    args = parser.parse_args()
    print(
        f"machine: {platform.machine()} {os.cpu_count()} cores, python {platform.python_version()}, "
        f"load average {os.getloadavg()[0]:.1f}"
    )
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        suite = folder / "suite.yaml"
        suite.write_text(yaml.safe_dump(SUITE))
        _, count, _ = timed(suite, folder / "warm", 1)  # compilation or cache load, table
        calls = captured_simulations(suite, folder / "capture")
        # every run simulates once; some maneuver types simulate a helper run too (a reference without
        # ESP): it is the suite's work, and the pure simulation repeats it as well
        assert len(calls) >= count, (len(calls), count)
        # (machine capacity, 1-process wall, N-process wall, pure simulation wall, and CPU seconds of
        # the pure simulation and of the 1-process suite: on a machine other work shares, the CPU
        # ratio is the steadier one)
        reps = []
        for k in range(args.runs):
            capacity = machine_speedup(args.jobs)
            pure, pure_cpu = pure_simulation(calls)
            one, n1, one_cpu = timed(suite, folder / "one", 1)
            many, n2, _ = timed(suite, folder / "many", args.jobs)
            assert n1 == n2 == count
            reps.append((capacity, one, many, pure, pure_cpu, one_cpu))
            print(
                f"  rep {k}: pure simulation {pure:.2f} s ({count / pure:.1f} runs/s); 1 process {one:.2f} s "
                f"({count / one:.1f} runs/s, {pure / one:.0%} of it; CPU {pure_cpu / one_cpu:.0%}), "
                f"{args.jobs} processes {many:.2f} s "
                f"({count / many:.1f} runs/s): {one / many:.2f}x; the machine's own {capacity:.2f}x"
            )
    one = statistics.median(r[1] for r in reps)
    many = statistics.median(r[2] for r in reps)
    pure = statistics.median(r[3] for r in reps)
    print(f"{count} runs; medians of {args.runs}:")
    print(f"  pure simulation (the step loop alone, same setups): {pure:.2f} s, {count / pure:.1f} runs/s")
    print(f"  1 process:   {one:.2f} s, {count / one:.1f} runs/s")
    print(
        f"  1-process suite throughput / pure simulation: {statistics.median(r[3] / r[1] for r in reps):.0%} "
        f"(median of the reps' ratios)  [target >= 85 %]; overhead {(one - pure) / count * 1e3:.1f} ms a run"
    )
    cpu = statistics.median(r[4] / r[5] for r in reps)
    overhead_cpu = statistics.median((r[5] - r[4]) / count * 1e3 for r in reps)
    print(f"  the same in this process's CPU time: {cpu:.0%}; overhead {overhead_cpu:.1f} CPU ms a run")
    print(f"  {args.jobs} processes: {many:.2f} s, {count / many:.1f} runs/s")
    print(
        f"  speed-up {statistics.median(r[1] / r[2] for r in reps):.2f}x (median of the reps' ratios)"
        f"  [target >= 1.8x on 2 cores]"
    )
    bar = 0.9 * args.jobs
    free = [r[1] / r[2] for r in reps if r[0] >= bar]
    capacity = statistics.median(r[0] for r in reps)
    print(f"  the machine's own {args.jobs}-process speed-up on a pure CPU loop (same reps): median {capacity:.2f}x;")
    print(
        f"  in the {len(free)} reps where it was >= {bar:.1f}x (the cores free): "
        + (f"median {statistics.median(free):.2f}x" if free else "none")
    )


if __name__ == "__main__":
    main()

"""Suite throughput: runs per second of a 100-run suite on 1 and on N worker processes.

The suite is the ISO 3888-1 lane change on the BMW over 5 road frictions x 5 entry speeds
x 4 variants (none, direct, duisburg, redesigned): 100 closed-loop runs of about 13 s
simulated each, written to a fresh store every time. A timing is the whole ``esp run``
path in this process (plan, start of the workers, simulation, metrics, Parquet writes),
after one warm-up run that loads the compiled step loop; 1-core and N-core timings
alternate so that the machine's load falls on both, and each rep first measures the
machine's own N-process speed-up on a pure CPU loop: on a shared machine the suite's
speed-up is read against it (the reps where the cores were free are summarised apart). Target: N = 2 gives >= 1.8 x the
1-core figure. Run: ``python bench/suite_throughput.py [--runs N] [--jobs N]``.
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import statistics
import tempfile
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


def timed(suite: Path, folder: Path, jobs: int) -> tuple[float, int]:
    shutil.rmtree(folder, ignore_errors=True)
    t0 = time.perf_counter()
    lines = suites.run_target(suite, None, None, folder, False, jobs=jobs)
    wall = time.perf_counter() - t0
    count = int(lines[0].split(" runs")[0])
    return wall, count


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
    print(f"machine: {platform.machine()} {os.cpu_count()} cores, python {platform.python_version()}")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        suite = folder / "suite.yaml"
        suite.write_text(yaml.safe_dump(SUITE))
        _, count = timed(suite, folder / "warm", 1)  # compilation or cache load, table
        reps = []  # (machine capacity, 1-process wall, N-process wall)
        for k in range(args.runs):
            capacity = machine_speedup(args.jobs)
            one, n1 = timed(suite, folder / "one", 1)
            many, n2 = timed(suite, folder / "many", args.jobs)
            assert n1 == n2 == count
            reps.append((capacity, one, many))
            print(
                f"  rep {k}: 1 process {one:.2f} s ({count / one:.1f} runs/s), {args.jobs} processes {many:.2f} s "
                f"({count / many:.1f} runs/s): {one / many:.2f}x; the machine's own {capacity:.2f}x"
            )
    one = statistics.median(r[1] for r in reps)
    many = statistics.median(r[2] for r in reps)
    print(f"{count} runs; medians of {args.runs}:")
    print(f"  1 process:   {one:.2f} s, {count / one:.1f} runs/s")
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

"""Wall time of ``esp report`` for a 245-run sweep (target <= 30 s on 2 cores).

Builds the store once from the bundled ``esp_sensitivity`` suite (ISO 3888-1 on the BMW, five
variants, driver preview x M_lim x M_th: 245 runs), then renders the whole report (index, sweep
page, figures in parallel, the interactive view over every run) several times and prints the
median, with the same report rendered in one process as the baseline of the parallel speed-up.
Run: ``python bench/report_time.py [--reps 3]``.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

from esp_cli import store, suites
from esp_cli.bundled import bundled_dir
from esp_cli.reporting.build import build_report


def _walls(work: Path, reps: int, jobs: int | None) -> list[float]:
    walls = []
    for k in range(reps):
        t0 = time.perf_counter()
        build_report(work / "store", work / f"report-{jobs}-{k}", jobs=jobs)
        walls.append(time.perf_counter() - t0)
    return walls


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--reps", type=int, default=3)
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="esp-report-bench-"))
    t0 = time.perf_counter()
    suites.run_target(bundled_dir("maneuvers") / "esp_sensitivity.yaml", None, None, work / "store", False, jobs=2)
    built = time.perf_counter() - t0
    n_runs = len(store.read_runs(work / "store"))
    parallel = _walls(work, args.reps, None)
    serial = _walls(work, args.reps, 1)
    size = sum(p.stat().st_size for p in (work / "report-None-0").rglob("*") if p.is_file())
    print(
        f"machine: {platform.machine()} {os.cpu_count()} cores, python {platform.python_version()}, "
        f"load average {os.getloadavg()[0]:.1f}"
    )
    print(f"store: {n_runs} runs, simulated in {built:.1f} s; report folder {size / 1e6:.1f} MB")
    print(
        f"report of {n_runs} runs, all cores: median {statistics.median(parallel):.1f} s "
        f"(runs {', '.join(f'{w:.1f}' for w in parallel)})  [target <= 30 s]"
    )
    ratio = statistics.median(serial) / statistics.median(parallel)
    print(
        f"report of {n_runs} runs, 1 process: median {statistics.median(serial):.1f} s "
        f"(runs {', '.join(f'{w:.1f}' for w in serial)}); 1 process / all cores {ratio:.2f}"
    )


if __name__ == "__main__":
    main()

"""First compilation of the step loop: what ``esp warmup`` (and the first ``esp run`` after an
install) waits for, cold, with numba's inliner as numba ships it and with the project's patch.

Each timing is a fresh process that runs ``esp warmup``'s work (the ISO 3888-1 lane change's step
loop, which serves every maneuver and variant of the default suite) with ``NUMBA_CACHE_DIR`` set to
an empty temporary folder, so nothing is loaded from a cache and the package's own cache is left
alone. Two kinds of process alternate in each rep, so that the machine's load falls on both:

* ``numba's inliner``: ``esp_cli.jit._share_scope_copies`` disabled before numba is loaded and
  everything compiled in the one process (the compilation as numba ships it; the in-run baseline);
* ``one process``: the project's inliner patch, but the controller's step compiled in the same
  process as the loop (``esp_cli.jit.COMPILE_ASIDE`` off): what the second process saves;
* ``esp``: as shipped (the controller's step compiled in a second process meanwhile,
  :func:`esp_cli.jit.compiled_aside`; its CPU time is counted in the child's).

Wall time and the child's CPU time (user + system) are printed per rep, then the medians and the
ratio of the medians. Target (issue: first run after install): <= 30 s for everything the default
suite needs. Run: ``python bench/first_compile.py [--reps 3]``.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time

CHILD = """
import sys
import esp_cli.jit as jit
if sys.argv[1] == "plain":
    jit._share_scope_copies = lambda: False
if sys.argv[1] in ("plain", "one"):
    jit.COMPILE_ASIDE = False
from esp_cli.suites import plan
from esp_cli.suites.execute import warm_up
from esp_cli.suites.spec import resolve_maneuver
assert warm_up(plan(resolve_maneuver("iso3888_1_100kmh"), None, ["direct"])[0]), "nothing was compiled"
if sys.argv[1] == "esp":  # the controller's step came from the second process, or the figure means nothing
    from esp_cli.esp.controller import controller_step
    stats = controller_step.stats
    assert sum(stats.cache_hits.values()) >= 1 and not sum(stats.cache_misses.values()), stats
"""


def timed(mode: str) -> tuple[float, float]:
    """Wall and CPU seconds of one cold compilation in a fresh process."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        env.pop("NUMBA_DISABLE_JIT", None)
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", CHILD, mode], env=env, check=True)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--reps", type=int, default=3)
    args = parser.parse_args()
    import numba

    python = platform.python_version()
    print(f"machine: {platform.machine()} {os.cpu_count()} cores, python {python}, numba {numba.__version__}")
    print(f"load average at start: {os.getloadavg()[0]:.1f}")
    results: dict[str, list[tuple[float, float]]] = {"plain": [], "one": [], "esp": []}
    for k in range(args.reps):
        for mode in results:
            wall, cpu = timed(mode)
            results[mode].append((wall, cpu))
            print(f"  rep {k} {mode:<5}: wall {wall:5.1f} s, CPU {cpu:5.1f} s", flush=True)
    med = {m: (statistics.median(r[0] for r in v), statistics.median(r[1] for r in v)) for m, v in results.items()}
    print(f"medians of {args.reps} cold compilations (load average at end {os.getloadavg()[0]:.1f}):")
    print(f"  numba's inliner: wall {med['plain'][0]:.1f} s, CPU {med['plain'][1]:.1f} s")
    print(f"  one process:     wall {med['one'][0]:.1f} s, CPU {med['one'][1]:.1f} s")
    print(f"  esp:             wall {med['esp'][0]:.1f} s, CPU {med['esp'][1]:.1f} s  [target <= 30 s]")
    for base, label in (("plain", "numba's inliner"), ("one", "one process")):
        wall, cpu = med["esp"][0] / med[base][0], med["esp"][1] / med[base][1]
        print(f"  ratio esp / {label}: wall {wall:.2f}, CPU {cpu:.2f}")


if __name__ == "__main__":
    main()

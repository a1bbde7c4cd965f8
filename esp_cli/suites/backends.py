"""Where a suite's specifications run: in this process, in worker processes, or on Dask.

Every path calls the same worker, :func:`esp_cli.suites.command.execute_rows`, on one
specification at a time; it writes its own runs to the store atomically (a temporary
file renamed into place), so the store is the same whichever path ran it, and a suite
stopped at any moment (Ctrl-C, kill -9, a lost worker) leaves only whole runs: the next
``esp run`` skips them by run id and does the rest.

* serial: ``jobs == 1`` or a single specification;
* local: a ``ProcessPoolExecutor`` of ``jobs`` processes (fork on Linux, so the workers
  start with the parent's imports and compiled step loop);
* Dask: ``scheduler="tcp://host:port"`` submits to an existing ``distributed`` cluster.
  Its workers need ``esp`` installed and must see the store folder and the vehicle and
  maneuver files under the same absolute paths (a shared file system).

Results come back as they finish (for the progress bar) and are put back in plan order.
"""

from __future__ import annotations

import gc
import math
import os
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

from ..errors import InputError

FAILED_STATUSES = ("failed", "diverged")


def default_jobs() -> int:
    """All cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


@dataclass
class Progress:
    """Specifications done of the total, runs stored, failures and an ETA, on one line."""

    total: int
    stream: object = None  # a text stream to draw on, or None for silence
    width: int = 24
    started: float = field(default_factory=time.perf_counter)
    done: int = 0
    runs: int = 0
    skipped: int = 0
    failures: int = 0

    def update(self, rows: list[tuple[dict, bool]]) -> None:
        self.done += 1
        self.runs += len(rows)
        self.skipped += sum(flag for _, flag in rows)
        self.failures += sum(row.get("status") in FAILED_STATUSES for row, _ in rows)
        if self.stream is not None:
            end = "\n" if self.done == self.total else ""
            self.stream.write("\r" + self.line() + end)
            self.stream.flush()

    def eta(self) -> float:
        """Seconds left, from the mean time per specification so far."""
        if self.done == 0:
            return math.nan
        elapsed = time.perf_counter() - self.started
        return elapsed / self.done * (self.total - self.done)

    def line(self) -> str:
        filled = int(self.width * self.done / max(self.total, 1))
        bar = "#" * filled + "." * (self.width - filled)
        elapsed = time.perf_counter() - self.started
        left = "done" if self.done == self.total else f"ETA {_clock(self.eta())}"
        return (
            f"[{bar}] {self.done}/{self.total} specs, {self.runs} runs ({self.skipped} stored before), "
            f"{self.failures} failed or diverged, {_clock(elapsed)} elapsed, {left}"
        )


def _clock(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "--:--"
    minutes, sec = divmod(int(round(seconds)), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}:{minutes:02d}:{sec:02d}" if hours else f"{minutes}:{sec:02d}"


def run_all(
    worker: Callable, tasks: list, jobs: int, scheduler: str | None, progress: Progress
) -> list[list[tuple[dict, bool]]]:
    """``worker(task)`` for every task, in plan order; ``progress`` sees each as it ends."""
    results: list = [None] * len(tasks)
    if scheduler:
        source = _dask(worker, tasks, scheduler)
    elif jobs > 1 and len(tasks) > 1:
        source = _processes(worker, tasks, min(jobs, len(tasks)))
    else:
        source = ((k, worker(task)) for k, task in enumerate(tasks))
    for k, rows in source:
        results[k] = rows
        progress.update(rows)
    return results


def _processes(worker: Callable, tasks: list, jobs: int) -> Iterator[tuple[int, list]]:
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    method = "fork" if sys.platform.startswith("linux") else None  # inherit the loaded step loop
    context = multiprocessing.get_context(method)
    # Move the parent's objects out of the collector's reach, so that the children's collections
    # do not write to (and so copy) every page they inherited.
    gc.freeze()
    pool = ProcessPoolExecutor(max_workers=jobs, mp_context=context)
    try:
        pending = {pool.submit(worker, task): k for k, task in enumerate(tasks)}
        while pending:
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                yield pending.pop(future), future.result()
    finally:  # Ctrl-C or an error: drop what has not started; runs already written stay whole
        pool.shutdown(wait=True, cancel_futures=True)
        gc.unfreeze()


def _dask(worker: Callable, tasks: list, address: str) -> Iterator[tuple[int, list]]:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise InputError(
            "--scheduler", None, "running on a Dask cluster needs the 'distributed' package: pip install 'esp[dask]'"
        ) from None
    try:
        client = Client(address, timeout="10s", set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError("--scheduler", None, f"cannot reach the Dask scheduler at {address!r}: {exc}") from None
    try:
        futures = client.map(worker, tasks, pure=False)
        index = {future.key: k for k, future in enumerate(futures)}
        for future in as_completed(futures, loop=client.loop):
            yield index[future.key], future.result()
    finally:
        client.close()

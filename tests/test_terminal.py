"""`esp run` on a terminal, as a person sees it (a pseudo-terminal of 80 columns): a progress bar
that counts runs and fits the width, the next command at the end, and Ctrl-C that stops within
2 s with exit code 130 and a whole store, while the step loop compiles and while runs run."""

from __future__ import annotations

import fcntl
import os
import pty
import re
import select
import signal
import struct
import sys
import termios
import time
from pathlib import Path

import pytest
import yaml

from esp_cli import store
from esp_cli.suites import plan
from esp_cli.suites.command import prepare_step_loop
from esp_cli.suites.spec import resolve_maneuver

COLUMNS = 80
ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]")


class Terminal:
    """``python -m esp_cli ARGS`` on a pseudo-terminal of COLUMNS x 24, read as it writes."""

    def __init__(self, args: list[str], cwd: Path, env: dict | None = None) -> None:
        self.pid, self.fd = pty.fork()
        if self.pid == 0:  # the child: a terminal of its own, as in a shell
            os.chdir(cwd)
            os.execvpe(sys.executable, [sys.executable, "-m", "esp_cli", *args], {**os.environ, **(env or {})})
        fcntl.ioctl(self.fd, termios.TIOCSWINSZ, struct.pack("HHHH", 24, COLUMNS, 0, 0))
        self.output = ""
        self.status: int | None = None

    def read(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end and self.status is None:
            ready, _, _ = select.select([self.fd], [], [], 0.05)
            if ready:
                try:
                    self.output += os.read(self.fd, 65536).decode(errors="replace")
                except OSError:  # the child closed the terminal
                    pass
            done, status = os.waitpid(self.pid, os.WNOHANG)
            if done:
                self.status = os.waitstatus_to_exitcode(status)

    def wait_for(self, text: str, seconds: float) -> bool:
        end = time.monotonic() + seconds
        while text not in self.output and time.monotonic() < end and self.status is None:
            self.read(0.1)
        return text in self.output

    def interrupt(self) -> float:
        """Ctrl-C as the terminal sends it (SIGINT to the foreground group); seconds to exit."""
        os.write(self.fd, b"\x03")
        sent = time.monotonic()
        self.read(10.0)
        return time.monotonic() - sent

    def lines(self) -> list[str]:
        """What the screen showed, line by line (each redraw of the bar a line of its own)."""
        return [line for line in re.split(r"[\r\n]", ANSI.sub("", self.output)) if line.strip()]

    def close(self) -> None:
        if self.status is None:
            os.kill(self.pid, signal.SIGKILL)
            os.waitpid(self.pid, 0)
        os.close(self.fd)


@pytest.fixture
def terminal():
    opened: list[Terminal] = []

    def start(*args, **kwargs) -> Terminal:
        opened.append(Terminal(*args, **kwargs))
        return opened[-1]

    yield start
    for t in opened:
        t.close()


def assert_whole(folder: Path) -> int:
    """Every stored run has its complete timeseries and no temporary file has a final name."""
    if not (folder / "runs").exists():
        return 0
    runs = store.read_runs(folder)
    for run_id in runs["run_id"]:
        assert not store.read_timeseries(folder, [run_id]).empty
    assert not [p for p in folder.rglob("*.parquet") if p.name.startswith(".")]
    return len(runs)


def test_ctrl_c_while_the_step_loop_compiles_stops_within_2_s(tmp_path, terminal):
    """An empty numba cache: the first run compiles (tens of seconds of LLVM); Ctrl-C during it."""
    t = terminal(["run", "iso3888_1_100kmh", "--esp", "none,direct", "--store", str(tmp_path / "store")], tmp_path,
                 {"NUMBA_CACHE_DIR": str(tmp_path / "empty_cache")})  # fmt: skip
    assert t.wait_for("loading the step loop", 240.0), t.output
    time.sleep(1.0)  # well inside the compilation
    took = t.interrupt()
    assert t.status == 130 and took < 2.0, (t.status, took, t.output[-500:])
    assert "interrupted" in t.output and "Traceback" not in t.output
    assert assert_whole(tmp_path / "store") == 0


def test_the_progress_bar_counts_runs_fits_80_columns_and_ctrl_c_keeps_the_store(tmp_path, terminal):
    """A suite of one lane change and one sine-with-dwell series on three cars (about 130 runs) on two processes:
    every line fits 80 columns, the bar counts runs; a second start interrupted while the runs run
    exits 130 within 2 s with every stored run whole, and a third finishes the rest."""
    prepare_step_loop(plan(resolve_maneuver("iso3888_1_100kmh"), None, ["direct"]))  # the cache the child loads
    suite = tmp_path / "suite.yaml"
    # three cars: about 130 runs, so that the suite is still running when Ctrl-C arrives (with the BMW
    # alone, 43 runs, it once finished in 2 s, before the interrupt, on a quiet machine)
    cars = ["bmw_530i_e60", "ford_escort", "vw_vanagon"]
    suite.write_text(yaml.safe_dump({"name": "terminal", "vehicles": cars, "variants": ["direct"],
                                     "maneuvers": ["iso3888_1_100kmh", "swd_fmvss126"]}))  # fmt: skip
    args = ["run", "suite.yaml", "--store", "store", "--jobs", "2"]  # short paths: every line can fit
    t = terminal(args, tmp_path)
    assert t.wait_for("runs ", 240.0), t.output[-1000:]  # planning and loading the loop: seconds, more under load
    took = t.interrupt()
    assert t.status == 130 and took < 2.0, (t.status, took, t.output[-500:])
    stored = assert_whole(tmp_path / "store")

    t = terminal(args, tmp_path)
    t.read(300.0)
    assert t.status == 0, t.output[-2000:]
    lines = t.lines()
    assert max(len(line) for line in lines) <= COLUMNS, max(lines, key=len)
    bars = [line for line in lines if line.startswith("runs ")]
    counts = [tuple(map(int, re.search(r"(\d+)/(\d+)", line).groups())) for line in bars]
    done, total = counts[-1]
    total_runs = assert_whole(tmp_path / "store")
    assert done == total == total_runs > 30  # runs, not the suite's 2 specifications
    assert stored < total_runs
    assert len({c[0] for c in counts}) > 2  # it moved on the way
    assert any(line.startswith("next, the comparison report: esp report") for line in lines)
    assert f"{total_runs} runs ({stored} already in the store" in t.output

"""esp_cli.jit.compiled_aside: a callee compiled in a second process while its caller compiles.

A throw-away module of two hot functions (the caller calls the callee, not inlined) is compiled
cold in a fresh process with an empty numba cache. With the context, the callee must come from
numba's on-disk cache (written by the second process: a cache hit, no miss in this process) and
give the closed-form result; on a warm cache no second process may start; where the second
process cannot compile the same types (an array whose layout pickling changes) this process must
compile the callee itself, with the same result."""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

MODULE = """
from typing import NamedTuple
from esp_cli.jit import hot

class Gain(NamedTuple):
    k: float

@hot
def callee(a, g):
    total = 0.0
    for i in range(a.shape[0]):
        total += a[i] * g.k
    return total

@hot
def caller(a, g):
    return callee(a, g) + 1.0
"""

SCRIPT = """
import json, sys
import numpy as np
from esp_cli import jit
started = []
original = jit._start_aside
jit._start_aside = lambda callee, args: started.append(1) or original(callee, args)
from asidepkg import caller, callee, Gain
if sys.argv[1] == "nostart":  # the second process cannot start: this one must compile as without it
    sys.executable = "/nonexistent/python"
if sys.argv[1] == "impatient":  # the second process too slow: this one compiles, the context ends quietly
    jit.ASIDE_WAIT_S = 0.01
a = np.arange(10.0)[::2] if sys.argv[1] == "strided" else np.arange(5.0)
g = Gain(2.0)
early = sys.argv[1] in ("early", "early-fails")  # started on entering the context, before the caller is called
if sys.argv[1] == "early-fails":  # the work inside fails at once: the second process is ended, not waited for
    import time
    kept = []
    jit._start_aside = lambda callee, args: started.append(1) or kept.append(original(callee, args)) or kept[-1]
    t0 = time.perf_counter()
    try:
        with jit.compiled_aside(caller, callee, (a, g), early=True):
            raise LookupError("no car")
    except LookupError:
        pass
    print(json.dumps({"started": len(started), "seconds": time.perf_counter() - t0,
                      "returncode": kept[0]["process"].returncode}))
    sys.exit(0)
with jit.compiled_aside(caller, callee, (a, g), early=early):
    at_entry = len(started)
    result = caller(a, g)
stats = jit._dispatcher(callee).stats
print(json.dumps({"result": result, "started": len(started), "at_entry": at_entry,
                  "hits": sum(stats.cache_hits.values()), "misses": sum(stats.cache_misses.values())}))
"""


def _run(tmp_path: Path, kind: str) -> dict:
    (tmp_path / "tmp").mkdir(exist_ok=True)  # the job files' folder: empty after every run
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache"), "TMPDIR": str(tmp_path / "tmp")}
    env.pop("NUMBA_DISABLE_JIT", None)
    env["PYTHONPATH"] = os.pathsep.join([str(tmp_path), env.get("PYTHONPATH", "")])
    done = subprocess.run(
        [sys.executable, "-c", SCRIPT, kind], env=env, capture_output=True, text=True, timeout=300, check=True
    )
    assert list((tmp_path / "tmp").iterdir()) == []
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.fixture
def package(tmp_path: Path) -> Path:
    (tmp_path / "asidepkg").mkdir()
    (tmp_path / "asidepkg" / "__init__.py").write_text(textwrap.dedent(MODULE))
    return tmp_path


@pytest.mark.skipif(os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0"), reason="compiles")
def test_callee_comes_from_the_second_process_then_nothing_starts(package: Path) -> None:
    cold = _run(package, "contiguous")
    assert cold["result"] == 2.0 * (0 + 1 + 2 + 3 + 4) + 1.0  # 21, closed form
    assert cold["started"] == 1
    assert (cold["hits"], cold["misses"]) == (1, 0), cold  # compiled by the second process, loaded here
    warm = _run(package, "contiguous")  # the caller loads from the cache: no second process
    assert warm["result"] == cold["result"]
    assert warm["started"] == 0, warm


@pytest.mark.skipif(os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0"), reason="compiles")
def test_early_starts_on_entry_when_the_callee_is_not_cached_then_nothing_starts(package: Path) -> None:
    cold = _run(package, "early")
    assert cold["result"] == 21.0
    assert (cold["at_entry"], cold["started"]) == (1, 1), cold  # before the caller was called, and only then
    assert (cold["hits"], cold["misses"]) == (1, 0), cold  # the callee from the second process
    warm = _run(package, "early")  # the callee's cache has the types: nothing starts
    assert (warm["at_entry"], warm["started"]) == (0, 0), warm
    assert warm["result"] == 21.0


@pytest.mark.skipif(os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0"), reason="compiles")
def test_early_second_process_is_ended_at_once_when_the_work_inside_fails(package: Path) -> None:
    out = _run(package, "early-fails")  # (and its job file removed: checked by _run)
    assert out["started"] == 1
    assert out["returncode"] == -9, out  # killed, not waited for
    assert out["seconds"] < 1.0, out  # its own start and compilation take several seconds


def test_cache_saves_wait_for_the_other_process_lock(tmp_path: Path) -> None:
    import threading

    fcntl = pytest.importorskip("fcntl")
    from numba.core import caching

    from esp_cli import jit

    cache = caching.IndexDataCacheFile(str(tmp_path), "f", ("stamp", 1))
    with open(tmp_path / ".esp-save.lock", "a") as other:  # the second process, inside a save
        fcntl.flock(other, fcntl.LOCK_EX)
        with jit._safe_saves(), jit._safe_saves():  # (nested: installed once, no lock on itself)
            saver = threading.Thread(target=cache.save, args=(("sig", "magic", "hash"), b"code"))
            saver.start()
            saver.join(0.5)
            blocked = saver.is_alive() and not (tmp_path / "f.nbi").exists()
            fcntl.flock(other, fcntl.LOCK_UN)
            saver.join(10)
    assert blocked  # it waited for the lock
    assert not saver.is_alive()
    assert cache._load_index() == {("sig", "magic", "hash"): "f.1.nbc"}  # and then saved
    assert cache.load(("sig", "magic", "hash")) == b"code"
    unlocked = caching.IndexDataCacheFile(str(tmp_path), "g", ("stamp", 1))
    with open(tmp_path / ".esp-save.lock", "a") as other:  # outside the context numba's save is its own
        fcntl.flock(other, fcntl.LOCK_EX)
        unlocked.save(("sig",), b"x")
    assert unlocked._load_index() == {("sig",): "g.1.nbc"}


@pytest.mark.parametrize("safe", [True, False])
def test_a_save_killed_midway_never_points_a_new_key_at_old_code(tmp_path: Path, monkeypatch, safe: bool) -> None:
    # An older build of the function left f.1.nbc (its index's stamp is now stale: a miss). A new
    # build's save is killed between its two writes. numba's own order (the index first) then
    # points the new key at the old code; the safe one (the data first) leaves a miss.
    from numba.core import caching

    from esp_cli import jit

    old = caching.IndexDataCacheFile(str(tmp_path), "f", ("old source", 1))
    old.save(("sig",), b"OLD machine code")
    new = caching.IndexDataCacheFile(str(tmp_path), "f", ("new source", 2))
    assert new.load(("sig",)) is None  # the stale index is not read

    class Killed(BaseException):
        pass

    writes = []
    real_index, real_data = caching.IndexDataCacheFile._save_index, caching.IndexDataCacheFile._save_data

    def second_write_dies(real):
        def write(self, *args):
            if writes:
                raise Killed
            writes.append(real)
            return real(self, *args)

        return write

    monkeypatch.setattr(caching.IndexDataCacheFile, "_save_index", second_write_dies(real_index))
    monkeypatch.setattr(caching.IndexDataCacheFile, "_save_data", second_write_dies(real_data))
    with contextlib.ExitStack() as stack:
        if safe:
            stack.enter_context(jit._safe_saves())
        with pytest.raises(Killed):
            new.save(("sig",), b"NEW machine code")
    monkeypatch.undo()
    fresh = caching.IndexDataCacheFile(str(tmp_path), "f", ("new source", 2))
    assert fresh.load(("sig",)) == (None if safe else b"OLD machine code")


@pytest.mark.skipif(os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0"), reason="compiles")
def test_types_the_second_process_cannot_make_are_compiled_here(package: Path) -> None:
    # a strided view pickles as a contiguous array: other numba types there, so it refuses (exit 3)
    out = _run(package, "strided")
    assert out["result"] == 2.0 * (0 + 2 + 4 + 6 + 8) + 1.0  # 41
    assert out["started"] == 1
    assert (out["hits"], out["misses"]) == (0, 1), out


@pytest.mark.skipif(os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0"), reason="compiles")
def test_a_second_process_that_cannot_start_changes_nothing(package: Path) -> None:
    out = _run(package, "nostart")
    assert out["result"] == 21.0
    assert out["started"] == 1  # tried
    assert (out["hits"], out["misses"]) == (0, 1), out  # and compiled here


@pytest.mark.skipif(os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0"), reason="compiles")
def test_a_second_process_past_its_time_is_ended_and_changes_nothing(package: Path) -> None:
    out = _run(package, "impatient")  # 10 ms: still starting when the caller asks for the callee
    assert out["result"] == 21.0
    assert out["started"] == 1
    assert (out["hits"], out["misses"]) == (0, 1), out  # compiled here, no error out of the context

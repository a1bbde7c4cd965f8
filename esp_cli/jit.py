"""The one compilation setting of the project's hot-path code.

Every step-loop function is decorated with :func:`hot`: numba's ``njit`` with an
on-disk cache, numpy's error model (no Python division checks in the loop) and the
fast-math flags that only allow re-association, contraction (FMA), reciprocal
multiplication and signed-zero freedom. NaN/inf semantics are kept, so divergence is
still detected. ``NUMBA_DISABLE_JIT=1`` runs the same code as plain Python.

Numba is imported when compiled code is first needed, not when a module defines it:
importing numba and loading its compiler costs about 0.5 s, which ``esp --help``,
``esp check`` and a re-run of stored runs never need. Until then :func:`hot` returns a
:class:`Hot` stand-in; the first call of any of them (or a look at a dispatcher
attribute such as ``stats``) imports numba, makes each stand-in's dispatcher with the
same ``njit`` options as an eager decoration would, and puts the dispatchers in place of
the stand-ins in every loaded module, so compiled callers see ordinary dispatchers as
globals and the compiled code (and numba's cache) is the same. Functions decorated
later are compiled eagerly. Inside :func:`interpreted` a stand-in runs its plain-Python
function instead (numba stays unloaded): for one-off checks of a file, never for a
result that is stored (fast-math compiled code may differ from Python in the last bit).

Numba's cache does not track calls between files: after editing a hot function,
delete the ``__pycache__/*.nbi``/``*.nbc`` files (``python -m esp_cli.jit --clear``)
or callers in other files keep a stale compiled copy.
"""

from __future__ import annotations

import functools
import sys
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

FASTMATH = {"contract", "arcp", "nsz", "reassoc"}

_LOCK = threading.RLock()
_PENDING: list[Hot] = []  # stand-ins made before numba was loaded
_njit: Callable | None = None  # numba's njit with the project's options, once loaded
_LOCAL = threading.local()  # .depth > 0 inside interpreted() on this thread


def _options(inline: bool, nogil: bool, borrowed: bool) -> dict[str, Any]:
    from numba.core.cpu import CPUTargetOptions

    options: dict[str, Any] = {"inline": "always"} if inline else {}
    if nogil:
        options["nogil"] = True
    # numba's switch for reference counting is a private option (numba 0.60-0.68 have it): without it a
    # ``borrowed`` function is compiled as any other, correct and a little slower
    if borrowed and hasattr(CPUTargetOptions, "_nrt"):
        options["_nrt"] = False
    return options


_SHARED_SCOPES = threading.local()  # .copies: source scope id -> its copy, inside one inlining


def _share_scope_copies() -> bool:
    """Make numba's IR inliner copy a function's variable scope once per inlining, not once per block.

    Written here because no numba release does it (0.60-0.68 checked). ``inline="always"`` copies the
    callee's IR with one ``copy.deepcopy`` per basic block, and every copied variable deep-copies the
    scope it lives in, i.e. every variable of the function: blocks x variables copies, twice per inlining.
    For the plant step inlined into the step loop (about 200 blocks, thousands of variables) that was
    3.7 million variable copies and 40-50 % of the first compilation (measured with cProfile and by timing
    numba's ``inline_function``). The original IR has one scope for all its blocks, and the inliner
    re-homes the inlined blocks in the caller's scope (``block.scope = scope``) after renaming the
    callee's variables by name, so one shared copy per inlining is what the copy should have been; the
    compiled code is the same (the step loop's records are bit-identical with and without the patch).
    Returns False, changing nothing, where numba's internals are not the expected ones."""
    import copy

    from numba.core import inline_closurecall, ir

    worker = getattr(inline_closurecall, "InlineWorker", None)
    original = getattr(worker, "inline_ir", None)
    if original is None or "__deepcopy__" in vars(ir.Scope) or hasattr(ir.Scope, "__slots__"):
        return False

    def scope_deepcopy(self, memo):
        copies = getattr(_SHARED_SCOPES, "copies", None)
        if copies is not None and id(self) in copies:
            return copies[id(self)]
        new = ir.Scope.__new__(ir.Scope)  # what copy.deepcopy does for a plain object, by hand
        memo[id(self)] = new
        if copies is not None:
            copies[id(self)] = new
        new.__dict__.update(copy.deepcopy(self.__dict__, memo))
        return new

    @functools.wraps(original)
    def inline_ir(self, *args, **kwargs):
        outer = getattr(_SHARED_SCOPES, "copies", None)
        _SHARED_SCOPES.copies = {}
        try:
            return original(self, *args, **kwargs)
        finally:
            _SHARED_SCOPES.copies = outer

    ir.Scope.__deepcopy__ = scope_deepcopy
    worker.inline_ir = inline_ir
    return True


def _compile(func: Callable, flags: tuple[bool, bool, bool]) -> Callable:
    from numba import njit

    return njit(cache=True, error_model="numpy", fastmath=FASTMATH, **_options(*flags))(func)


class Hot:
    """A :func:`hot` function before numba is loaded: calls it compiled (loading numba and
    every pending dispatcher first), or as plain Python inside :func:`interpreted`."""

    __slots__ = ("py_func", "_flags", "_dispatcher", "__dict__", "__weakref__")

    def __init__(self, func: Callable, flags: tuple[bool, bool, bool]) -> None:
        self.py_func = func
        self._flags = flags
        self._dispatcher: Callable | None = None
        functools.update_wrapper(self, func)

    def __call__(self, *args, **kwargs):
        if self._dispatcher is None:
            if getattr(_LOCAL, "depth", 0) > 0:
                return self.py_func(*args, **kwargs)
            load()
        return self._dispatcher(*args, **kwargs)

    def __getattr__(self, name: str):  # a dispatcher's attribute (stats, signatures, ...)
        if name.startswith("__") or name in Hot.__slots__:
            raise AttributeError(name)
        load()
        return getattr(self._dispatcher, name)

    def __reduce__(self):  # pickled by name, as a dispatcher or function is
        return (_by_name, (self.py_func.__module__, self.py_func.__qualname__))

    def __repr__(self) -> str:
        return f"<hot {self.py_func.__module__}.{self.py_func.__qualname__} (numba not loaded yet)>"


def _by_name(module: str, qualname: str):
    import importlib

    obj: Any = importlib.import_module(module)
    for part in qualname.split("."):
        obj = getattr(obj, part)
    return obj


def load() -> None:
    """Import numba, make the dispatchers of every stand-in and put them in place of the
    stand-ins in the loaded modules (idempotent; :func:`hot` compiles eagerly from then on)."""
    global _njit
    with _LOCK:
        if _njit is not None:
            return
        _share_scope_copies()
        for stub in _PENDING:
            stub._dispatcher = _compile(stub.py_func, stub._flags)
        _njit = _compile
        # A stand-in kept elsewhere (a closure, a container) still works: called, it forwards to its
        # dispatcher, and in compiled code it types as one (numba reads ``_numba_type_``, forwarded).
        for module in list(sys.modules.values()):
            namespace = getattr(module, "__dict__", None)
            if not isinstance(namespace, dict):
                continue
            for name, value in list(namespace.items()):
                if type(value) is Hot and value._dispatcher is not None:
                    namespace[name] = value._dispatcher
        _PENDING.clear()


def loaded() -> bool:
    """Whether numba has been loaded for the hot functions (:func:`load`)."""
    return _njit is not None


@contextmanager
def interpreted() -> Iterator[None]:
    """Run hot functions that are not compiled yet as plain Python on this thread (numba stays
    unloaded); once numba is loaded they run compiled as ever. For checks whose result is not
    stored: compiled fast-math code may differ from Python in the last bit."""
    _LOCAL.depth = getattr(_LOCAL, "depth", 0) + 1
    try:
        yield
    finally:
        _LOCAL.depth -= 1


def hot(func=None, *, inline: bool = False, nogil: bool = False, borrowed: bool = False):
    """Compile ``func`` for the step loop.

    ``inline=True`` inlines it at numba-IR level into its callers: for functions that
    take the large read-only parameter tuples (tyre coefficients, the plant, the engine
    maps), whose by-value passing would otherwise be copied on every call (about 10 % of
    a step), and for small helpers called several times per tyre that LLVM leaves as calls.
    ``nogil=True`` releases the GIL, so threads run batched sweeps on all cores.
    ``borrowed=True`` compiles it without numba's reference counting (numba's ``_nrt``
    option off): its arrays are borrowed from the caller, who holds them for the call. Only
    for functions that allocate nothing and return no array. numba increfs each array
    argument on entry and decrefs it after its last use; its pruner removes the pair where
    every path reaches one decref, but (measured) not in a function with two or more calls
    that can raise (any non-inlined compiled call): two atomic operations per array and
    call, about 14 ns on the bench machine (the controller's 12 arrays: 0.2 us a sample).

    Before numba is loaded this returns a :class:`Hot` stand-in (module docstring).
    """

    def wrap(f):
        flags = (inline, nogil, borrowed)
        with _LOCK:
            if _njit is not None:
                return _njit(f, flags)
            stub = Hot(f, flags)
            _PENDING.append(stub)
            return stub

    return wrap if func is None else wrap(func)


COMPILE_ASIDE = True  # False: compile everything in this process (bench/first_compile.py's baseline)
ASIDE_WAIT_S = 300.0  # the longest a caller's compilation waits for the second process


def _dispatcher(func):
    """The numba dispatcher of a :func:`hot` function (numba loaded if it was not)."""
    if type(func) is Hot:
        load()
        return func._dispatcher
    return func


@contextmanager
def compiled_aside(caller, callee, args: tuple, early: bool = False) -> Iterator[None]:
    """Compile ``callee`` for ``args`` in a second process while ``caller`` compiles in this one.

    Written here because numba compiles a function's callees one after the other in the caller's
    process. The step loop's first compilation (``bench/first_compile.py``) spends about 15 s of its
    40 in the controller's step, which the loop only calls (``@hot``, not inlined), and the loop's
    own typing reaches that call after about 8 s: on a second core the controller is compiled
    meanwhile. Inside this context, a miss of ``caller`` in numba's on-disk cache (a compilation is
    coming; a hit starts nothing) starts ``python -P -m esp_cli.jit --compile-aside FILE`` (this
    process's ``esp_cli`` first on its path), which compiles ``callee`` for the numba types of
    ``args`` into the same on-disk cache; the first time ``caller``'s compilation asks for ``callee``
    with those types, it waits for that process (at most ``ASIDE_WAIT_S``) and then finds it in the
    cache. Whatever goes wrong there (the process cannot start, fails, is slow, other types are
    asked for) ends the same way: this process compiles ``callee`` itself, as without the context.
    At the context's end the second process is waited for (it may be writing numba's cache), and
    killed only past ``ASIDE_WAIT_S``, or at once when the work inside raised; a kill at any point
    (Ctrl-C's ``os._exit`` kills it through its parent's death too) leaves numba's cache readable
    and right (:func:`_safe_saves`). Nothing starts with one core, or with the JIT off. The
    compiled code is numba's either way.

    ``early``: start the second process on entering the context when ``callee``'s on-disk cache
    lacks those types (:func:`_cached`: its index is read, nothing is loaded), not when ``caller``
    first misses: the work inside the context before ``caller``'s first call (the step loop's
    warm-up builds the car there, compiling the tyre model: about 3 s) then overlaps the callee's
    compilation too. ``args`` must then have the types ``caller`` will call ``callee`` with, known
    before anything inside runs. When the cache cannot be read that way, the second process starts
    at ``caller``'s first miss as without ``early``; when ``callee`` is cached, none starts. (A
    ``caller`` found in its cache while ``callee`` is not, which a fresh install never has, lets the
    second process compile for nothing and the context's end waits for it: after an edit of the
    callee's file without ``python -m esp_cli.jit --clear``, which leaves the caller's cached copy
    stale anyway.)"""
    import os

    disabled = os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0")
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    if not COMPILE_ASIDE or disabled or cores < 2:
        yield
        return
    caller, callee = _dispatcher(caller), _dispatcher(callee)
    cache = getattr(caller, "_cache", None)
    if cache is None or not hasattr(callee, "compile") or not hasattr(cache, "load_overload"):
        yield
        return
    child: dict[str, Any] = {}

    def load_overload(sig, target_context):
        found = type(cache).load_overload(cache, sig, target_context)
        if found is None and "started" not in child:
            child["started"] = True
            child.update(_start_aside(callee, args) or {})
        return found

    def compile_callee(sig):
        import subprocess

        process = child.get("process")
        if process is not None and not child.get("waited") and tuple(sig) == child["types"]:
            child["waited"] = True
            try:
                process.wait(timeout=ASIDE_WAIT_S)
            except subprocess.TimeoutExpired:  # too slow: compile here too (it is left to finish its write)
                pass
        return type(callee).compile(callee, sig)

    with _ASIDE_LOCK, _safe_saves():  # one context at a time: each installs and removes the same attributes
        failed = False
        try:
            if early:
                cached = _cached(callee, args)
                if cached is not None:  # known now: start it (a miss), or nothing later (a hit)
                    child["started"] = True
                    if not cached:
                        child.update(_start_aside(callee, args) or {})
            cache.load_overload = load_overload  # instance attributes shadow the methods for this context
            callee.compile = compile_callee
            yield
        except BaseException:
            failed = True  # nothing inside needs the callee any more: the second process is ended at once
            raise
        finally:
            vars(cache).pop("load_overload", None)
            vars(callee).pop("compile", None)
            _end_aside(child, at_once=failed)


@contextmanager
def _safe_saves() -> Iterator[None]:
    """numba's on-disk cache saves in this process made safe against the second process of
    :func:`compiled_aside` saving at the same time and against a kill at any point.

    Written here because numba's save (``IndexDataCacheFile.save``, numba 0.60-0.68) reads a
    function's index, names a data file after the entries it finds, writes the index, then the
    data. Two processes saving *different* signatures of one function at once (a helper both the
    plant and the controller call) could take the same data file's name, the index then pointing
    one signature at the other's machine code; and a process killed between the index and the data
    (Ctrl-C: the CLI's ``os._exit`` takes the second process down through its parent's death) could
    leave a new entry pointing at an older data file of that name, which numba would load. Here a
    save runs under an exclusive ``flock`` on ``.esp-save.lock`` in the cache's folder (the two
    processes take turns), and writes the data before the index: killed in between, the index
    does not name the new entry and numba compiles again. Today every helper both processes
    compile has one signature. Where numba's cache internals or ``fcntl`` are not as expected the
    save is numba's own. Nested uses install it once."""
    try:
        import fcntl
        import itertools

        from numba.core import caching
    except ImportError:
        yield
        return
    original = caching.IndexDataCacheFile.save
    needed = ("_cache_path", "_load_index", "_data_name", "_save_data", "_save_index")
    if getattr(original, "esp_safe", False) or not all(
        hasattr(caching.IndexDataCacheFile, n) for n in needed[1:]
    ):  # installed by an outer context already, or not the numba this was written for
        yield
        return

    def save(self, key, data):
        try:
            handle = open(Path(self._cache_path) / ".esp-save.lock", "a")  # noqa: SIM115 - held across the save
        except (OSError, AttributeError):
            return original(self, key, data)
        with handle:  # the lock goes with the file's closing
            try:
                fcntl.flock(handle, fcntl.LOCK_EX)
                overloads = self._load_index()
                data_name = overloads.get(key)
                if data_name is not None:  # a key saved before: its data file is replaced (numba does so too)
                    self._save_data(data_name, data)
                    return None
                existing = set(overloads.values())
                data_name = next(n for n in map(self._data_name, itertools.count(1)) if n not in existing)
                overloads[key] = data_name
            except (OSError, AttributeError):
                return original(self, key, data)
            self._save_data(data_name, data)  # the data first, then the index that names it
            self._save_index(overloads)
            return None

    save.esp_safe = True
    caching.IndexDataCacheFile.save = save
    try:
        yield
    finally:
        caching.IndexDataCacheFile.save = original


_ASIDE_LOCK = threading.RLock()


def _end_aside(child: dict[str, Any], at_once: bool = False) -> None:
    """Let the second process finish (it may be writing numba's cache), kill it only past
    ``ASIDE_WAIT_S`` (``at_once``: now, when the context's work failed: with an early start a
    car that cannot be built would otherwise keep its error waiting for a whole compilation;
    a kill inside a save is safe, :func:`_safe_saves`), and remove its job file if it did not."""
    import contextlib
    import os
    import subprocess

    process = child.get("process")
    if process is not None:
        try:
            process.wait(timeout=0 if at_once else ASIDE_WAIT_S)
        except subprocess.TimeoutExpired:  # too slow: end it (the caller has what it needs)
            process.kill()
            process.wait()
        except BaseException:  # interrupted while waiting: end it, and let the interruption go on
            process.kill()
            process.wait()
            raise
        finally:
            with contextlib.suppress(OSError):
                os.unlink(child["job"])


def _cached(dispatcher, args: tuple) -> bool | None:
    """Whether ``dispatcher`` has the numba types of ``args`` compiled in this process or in its
    on-disk cache's index (valid for its source as it is now), without loading anything; None when
    that cannot be told (no cache, untypable arguments, or numba's cache internals, read here
    through their private names, are not what numba 0.60-0.68 has)."""
    try:
        from numba import typeof

        types = tuple(typeof(a) for a in args)
        if types in dispatcher.overloads:
            return True
        cache = dispatcher._cache
        key = cache._index_key(types, dispatcher.targetctx.codegen())
        return key in cache._cache_file._load_index()
    except Exception:  # noqa: BLE001 - any failure only means: not known here
        return None


def _start_aside(callee, args: tuple) -> dict[str, Any] | None:
    """Start the process that compiles ``callee`` for the types of ``args`` (:func:`compiled_aside`):
    its ``process``, ``job`` file and the ``types`` it compiles; None if it cannot be started."""
    import contextlib
    import os
    import pickle
    import subprocess
    import tempfile

    from numba import typeof

    name = None
    try:
        types = tuple(typeof(a) for a in args)
        job = {
            "module": callee.py_func.__module__,
            "qualname": callee.py_func.__qualname__,
            "args": args,
            "types": [str(t) for t in types],
        }
        handle, name = tempfile.mkstemp(prefix="esp-compile-aside-", suffix=".pickle")
        with os.fdopen(handle, "wb") as file:
            pickle.dump(job, file)
        package_root = str(Path(__file__).resolve().parent.parent)  # this esp_cli, not another on the path
        env = {
            **os.environ,
            "PYTHONPATH": os.pathsep.join(p for p in (package_root, os.environ.get("PYTHONPATH")) if p),
        }
        command = [sys.executable, "-P", "-m", "esp_cli.jit", "--compile-aside", name, str(os.getpid())]
        process = subprocess.Popen(
            command, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env
        )
    except Exception:  # noqa: BLE001 - untypable or unpicklable arguments, no interpreter, no temp space
        if name is not None:
            with contextlib.suppress(OSError):
                os.unlink(name)
        return None
    return {"process": process, "job": name, "types": types}


def _compile_aside_main(path: str, parent: int | None = None) -> int:
    """The second process of :func:`compiled_aside`: compile the job in ``path`` (and delete it);
    it ends with process ``parent``. Exit code 0: compiled or loaded into numba's cache; 3: the
    arguments' types differ here."""
    import os
    import pickle

    if parent is not None:
        from .processes import die_with_parent

        die_with_parent(parent)
    try:
        with open(path, "rb") as file:
            job = pickle.load(file)
    finally:
        os.unlink(path)
    load()
    from numba import typeof

    types = tuple(typeof(a) for a in job["args"])
    if [str(t) for t in types] != job["types"]:  # e.g. an array's layout lost in pickling
        return 3
    with _safe_saves():
        _dispatcher(_by_name(job["module"], job["qualname"])).compile(types)
    return 0


def clear_cache() -> int:
    """Delete the package's numba cache files; returns how many were removed."""
    count = 0
    for pattern in ("*.nbi", "*.nbc", ".esp-save.lock"):
        for path in Path(__file__).resolve().parent.rglob(pattern):
            path.unlink(missing_ok=True)
            count += 1
    return count


if __name__ == "__main__" and "--clear" in sys.argv:
    print(f"removed {clear_cache()} cache files")
elif __name__ == "__main__" and len(sys.argv) in (3, 4) and sys.argv[1] == "--compile-aside":
    # run as a script: the package's own module holds the stand-ins, not this __main__ copy
    from esp_cli import jit as _package_jit

    sys.exit(_package_jit._compile_aside_main(sys.argv[2], int(sys.argv[3]) if len(sys.argv) == 4 else None))

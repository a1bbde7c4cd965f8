"""Start-up (bench/startup.py has the timings): what a command loads decides how long it takes, so
these tests pin what it must not load, in a fresh interpreter each. ``esp --help`` and ``esp check``
load none of the numerics (numba, pandas, scipy, pyarrow, not even numpy), and
a re-run of a suite whose runs are all stored reads the store's index: no numba, pandas or scipy,
no step loop, no timeseries. The index's answer is the one the runs' files give (the rows of the
usual resume, the same KPI table), and a damaged run is never hidden by it. The numba stand-ins
that make this possible (:mod:`esp_cli.jit`) are checked too: plain Python inside
``interpreted()``, the very dispatchers once numba loads."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from esp_cli import store, suites
from esp_cli.bundled import bundled_dir

VEHICLE = bundled_dir("vehicles") / "bmw_530i_e60.yaml"
MANEUVER = bundled_dir("maneuvers") / "iso3888_1_100kmh.yaml"
HEAVY = ("numba", "llvmlite", "pandas", "scipy", "scipy.signal", "pyarrow", "matplotlib", "numpy")

# `esp ARGS` as the console script runs it, then what it loaded (one JSON line at the end)
PROBE = """
import json, sys
from esp_cli.cli import app
try:
    app(sys.argv[1:], prog_name="esp")
    code = 0
except SystemExit as exc:
    code = exc.code
print("LOADED " + json.dumps({"code": code, "heavy": sorted(m for m in HEAVY if m in sys.modules)}))
""".replace("HEAVY", repr(HEAVY))


def esp_fresh(*args: str) -> tuple[str, int, set[str]]:
    """Run ``esp ARGS`` in a fresh interpreter: (its output, exit code, the heavy modules it loaded)."""
    done = subprocess.run(
        [sys.executable, "-c", PROBE, *args], capture_output=True, text=True, env={**os.environ, "COLUMNS": "100"}
    )
    *lines, last = done.stdout.rstrip("\n").split("\n")
    assert last.startswith("LOADED "), done.stdout + done.stderr
    report = json.loads(last.removeprefix("LOADED "))
    return "\n".join(lines), report["code"], set(report["heavy"])


@pytest.mark.parametrize(
    ("args", "allowed"),
    [
        (("--help",), set()),
        (("check", str(MANEUVER)), set()),  # the schema only: pydantic and YAML
        (("check", str(VEHICLE)), set()),  # and the plant's checks, in plain Python
    ],
    ids=["help", "check maneuver", "check vehicle"],
)
def test_help_and_check_load_no_numerics(args, allowed):
    output, code, heavy = esp_fresh(*args)
    assert code == 0, output
    assert heavy <= allowed, f"esp {' '.join(args)} loaded {sorted(heavy - allowed)}"
    if args[0] == "check":  # and still checked the file as before: the vehicle's figures from its tyres
        assert ": maneuver 'ISO 3888-1" in output or "C_F 90 kN/rad, C_R 113 kN/rad" in output, output


def test_one_run_loads_no_pandas(tmp_path):
    """A one-run `esp run` simulates, computes its figures and writes its two files without pandas
    (0.35-0.45 s of its start-up: bench/startup.py); the run is stored as pandas reads it."""
    output, code, heavy = esp_fresh(
        "run", "step_steer_iso7401", "--esp", "none", "--jobs", "1", "--store", str(tmp_path)
    )
    assert code == 0, output
    assert output.startswith("1 runs (0 already in the store"), output
    assert "pandas" not in heavy and "scipy.signal" not in heavy, sorted(heavy)
    runs = store.read_runs(tmp_path)
    assert runs["status"].tolist() == ["ok"] and store.read_timeseries(tmp_path, runs["run_id"])["t"].max() > 5.0


def _rows_equal(a: dict, b: dict) -> bool:
    def same(x, y) -> bool:
        if isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y):
            return True
        return bool(x == y) if x is not None and y is not None else x is y

    return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)


def test_a_rerun_of_stored_runs_reads_the_index_only(tmp_path):
    folder = tmp_path / "store"
    target = suites.resolve_maneuver("step_steer_iso7401")
    first = suites.run_target(target, None, "none,direct", folder, False, jobs=1, kpi="full")
    assert first[0].startswith("2 runs (0 already in the store") and (folder / store.INDEX_FILE).is_file()

    # a fresh process: every row from the index, nothing simulated, no numerics loaded
    output, code, heavy = esp_fresh("run", str(target), "--esp", "none,direct", "--store", str(folder), "--kpi", "full")
    assert code == 0, output
    assert heavy <= {"numpy", "pyarrow"}, f"a re-run of stored runs loaded {sorted(heavy - {'numpy', 'pyarrow'})}"

    # the same answer as the resume that reads every run's files (no index)
    from esp_cli.suites.command import run_suite

    indexed = run_suite(target, None, "none,direct", folder, False)
    (folder / store.INDEX_FILE).unlink()
    resumed = run_suite(target, None, "none,direct", folder, False)
    assert [skipped for _, skipped in indexed] == [skipped for _, skipped in resumed] == [True, True]
    assert all(_rows_equal(a, b) for (a, _), (b, _) in zip(indexed, resumed, strict=True))
    again = suites.run_target(target, None, "none,direct", folder, False, jobs=1, kpi="full")
    assert output.splitlines() == again == [first[0].replace("(0 already", "(2 already"), *first[1:]]


def test_a_tyre_file_changed_between_two_suites_is_seen_though_a_suite_looks_at_it_once(tmp_path):
    # A suite looks at each car's files once for its specifications' keys (stored.spec_key's shared
    # fingerprints); the next suite must look again: a changed tyre file is a new car, run again.
    import shutil

    from esp_cli.suites.stored import spec_key

    car = tmp_path / "car"
    shutil.copytree(VEHICLE.parent / "tyres", car / "tyres")
    shutil.copy(VEHICLE, car / "bmw.yaml")
    folder, target = tmp_path / "store", suites.resolve_maneuver("step_steer_iso7401")
    first = suites.run_target(target, str(car / "bmw.yaml"), "none", folder, False, jobs=1)
    assert first[0].startswith("1 runs (0 already in the store"), first[0]
    again = suites.run_target(target, str(car / "bmw.yaml"), "none", folder, False, jobs=1)
    assert again[0].startswith("1 runs (1 already in the store"), again[0]
    specs = suites.plan(target, str(car / "bmw.yaml"), "none,direct")
    shared: dict = {}
    assert [spec_key(s, shared) for s in specs] == [spec_key(s) for s in specs] and len(shared) == 1
    tyre = next((car / "tyres").glob("*.tir"))
    tyre.write_text(tyre.read_text() + "! a comment: another file, the same tyre\n")
    changed = suites.run_target(target, str(car / "bmw.yaml"), "none", folder, False, jobs=1)
    assert changed[0].startswith("1 runs (0 already in the store"), changed[0]


def test_the_index_never_hides_a_damaged_run(tmp_path):
    folder = tmp_path / "store"
    target = suites.resolve_maneuver("step_steer_iso7401")
    pairs = suites.command.run_suite(target, None, "none,direct", folder, False)
    (row, _), (other, _) = pairs
    ts = folder / "timeseries" / f"{row['run_id']}.parquet"
    ts.write_bytes(ts.read_bytes()[:-100])  # truncated (the index's stamp of it no longer holds)
    lines = suites.run_target(target, None, "none,direct", folder, False, jobs=1)
    assert lines[0].startswith("2 runs (1 already in the store"), lines[0]  # run again, the other read
    assert store.stored_run(folder, row["run_id"]) is not None
    # a runs row replaced by another file of the same run (a new inode): not the one indexed
    path = folder / "runs" / f"{other['run_id']}.parquet"
    data = path.read_bytes()
    path.unlink()
    path.write_bytes(data)
    index = store.read_index(folder)
    assert not store.index_current(folder, other["run_id"], index["runs"][other["run_id"]])
    assert suites.run_target(target, None, "none,direct", folder, False, jobs=1)[0].startswith("2 runs (2 already")
    assert store.index_current(folder, other["run_id"], store.read_index(folder)["runs"][other["run_id"]])


STAND_INS = """
import json, sys
from esp_cli import jit
from esp_cli.vehicle import plant, tyre
from esp_cli.vehicle.model import load_vehicle, read_vehicle, static_cornering_stiffness
assert "numba" not in sys.modules and isinstance(tyre.mf_forces, jit.Hot) and plant.mf_forces is tyre.mf_forces
vehicle, checked = read_vehicle(sys.argv[1])
with jit.interpreted():
    python = static_cornering_stiffness(checked)
assert "numba" not in sys.modules and not jit.loaded()
same, compiled_plant = load_vehicle(sys.argv[1])  # a run's plant: numba loads, the stand-ins give way
from numba.core.registry import CPUDispatcher
assert same is vehicle and jit.loaded()
assert isinstance(tyre.mf_forces, CPUDispatcher) and plant.mf_forces is tyre.mf_forces
compiled = static_cornering_stiffness(compiled_plant)
print(json.dumps([python, compiled]))
"""


@pytest.mark.skipif(os.environ.get("NUMBA_DISABLE_JIT") == "1", reason="nothing is compiled")
def test_hot_functions_are_stand_ins_until_numba_is_needed():
    done = subprocess.run([sys.executable, "-c", STAND_INS, str(VEHICLE)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    python, compiled = json.loads(done.stdout)
    # the same tyre formulas, plain Python against compiled fast-math code: equal to rounding
    assert python == pytest.approx(compiled, rel=1e-12)


SNIPPETS = [
    "base: &b {mass: 1500 kg, note: 'a: b'}\ncar:\n  <<: *b\n  mass: 1600 kg\n",
    'text: |\n  two\n  lines\nfolded: >\n  one\n  line\nq: "tab\\there \\u00e9"\n',
    "ints: [0o17, 0x1F, 1_000, 1:30, -0]\nfloats: [1e3, .inf, -.Inf, .nan, 6.5e-1, 1.]\n",
    "flags: [yes, No, on, OFF, true, ~, null, '']\nwhen: 2001-12-14t21:59:43.10-05:00\nday: 2002-12-14\n",
    "nested: {a: [1, {b: [2, [3, {c: d}]]}]}\nempty: {}\nlist: []\n? complex key\n: value\n",
    "unicode: Fahrzeug \u00fc\u00df \u2013 \u6e2c\u8a66 \U0001f697\n# a comment: with colon\nkey: value # trailing\n",
]
BROKEN = [
    "a: 1\na: 2\n",  # a duplicate key (the loader's own check)
    "a: [1, 2\n",  # unclosed flow sequence
    "a: b: c\n",  # mapping values not allowed here
    "\ta: 1\n",  # a tab
    "a: !!int x\n",  # a scalar that cannot be constructed
    "a: *nowhere\n",  # an undefined alias
    "- a\nb: c\n",  # a block sequence then a mapping
    "a: 1\n---\nb: 2\n",  # two documents
]


def _files() -> list[Path]:
    root = Path(__file__).resolve().parent.parent
    return sorted(p for folder in ("vehicles", "maneuvers", "tests") for p in (root / folder).rglob("*.yaml"))


def test_the_fast_yaml_reader_reads_as_the_pure_one():
    """esp_cli.config.loader reads YAML with libyaml's parser where PyYAML's pure one would read the
    same, for start-up (a vehicle file in 11 ms, not 90 ms): every YAML file of the project and a set
    of tricky texts give the same data as the pure reader (the reference), and a text it refuses is
    refused with the pure reader's message, word for word."""
    import yaml

    from esp_cli.config import loader

    if loader._CLoader is None:
        pytest.skip("PyYAML was built without libyaml: the pure reader reads everything")
    texts = [p.read_text(encoding="utf-8") for p in _files()] + SNIPPETS
    assert len(texts) > 30
    for text in texts:
        assert not loader._PURE_ONLY.search(text) and loader._shallow(text)  # the fast reader reads it
        assert loader._load(text) == yaml.load(text, Loader=loader._Loader), text[:200]
    for text in BROKEN:
        with pytest.raises(Exception) as fast:
            loader._load(text)
        with pytest.raises(Exception) as pure:
            yaml.load(text, Loader=loader._Loader)
        assert type(fast.value) is type(pure.value) and str(fast.value) == str(pure.value), text
    deep = "a: " + "[" * 5000 + "]" * 5000 + "\n"  # deeper than libyaml's C recursion should go: pure reader
    assert not loader._shallow(deep)

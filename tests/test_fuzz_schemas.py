"""Fuzzing the YAML schemas: malformed files and out-of-range values give clean errors, never a traceback.

A clean error is what ``esp check`` and ``esp run`` print for an :class:`~esp_cli.errors.InputError`:
exit code 2 and one line ``error: FILE: FIELD: REASON`` (no field where there is none, e.g. a YAML
syntax error). Any other exception escaping the command fails the test, with its traceback.

The properties call the ``check`` command function itself in-process (the code ``esp check`` runs,
1-30 ms a file; ``typer.Exit`` carries the exit code) and, for files that pass, what ``esp run`` does
before it simulates (``suites.plan``). Parametrized end-to-end cases go through typer's ``CliRunner``
(``esp check`` and ``esp run``) and one test through a real ``python -m esp_cli check`` process.

Inputs: the bundled vehicle, maneuver and suite files (plus a ``straight_braking`` maneuver, the one
type no bundled file has) as seeds, mutated on the parsed tree (a key deleted; a value replaced by a
random object, by a value of the field's dimension near or beyond its bounds, or scaled by 0, -1 or
1e300; a known or unknown key added; 2-4 of these at once) or on the text (truncated, control bytes,
tabs and YAML punctuation inserted, a line duplicated, a value replaced by raw YAML such as a
5000-digit integer, 3000 nested brackets or an alias cycle), and fully random YAML documents and bytes.
Field names, units and bounds come from the pydantic models, so new fields are fuzzed without edits.

Reproducibility: every property runs with ``derandomize=True`` and no example database, so CI runs
the same examples on every machine and a failure reproduces exactly from the printed example (with a
random seed a red build would depend on luck, and with a database on the machine's history). To look
for new failures locally, set ``ESP_FUZZ_RANDOM=1`` (random seeds) and ``ESP_FUZZ_EXAMPLES`` (a
multiplier of the example counts): ``ESP_FUZZ_RANDOM=1 ESP_FUZZ_EXAMPLES=20 pytest tests/test_fuzz_schemas.py``.
``pytest --hypothesis-show-statistics`` shows the share of mutants accepted and rejected.

The bugs these properties found are pinned by the tests at the end, each with its minimal input.
A crash site that must be tolerated for a while goes in ``KNOWN_CRASHES`` (exact exception type,
file and function) with an ``xfail(strict=True)`` test of its own; there are none now.
"""

from __future__ import annotations

import copy
import io
import itertools
import math
import os
import re
import shutil
import subprocess
import sys
import traceback
import typing
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import pytest
import typer
import yaml
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from pydantic import BaseModel
from typer.testing import CliRunner

from esp_cli import suites
from esp_cli.bundled import bundled_dir
from esp_cli.cli import app, check
from esp_cli.config import units
from esp_cli.config.maneuver import Maneuver, ManeuverType
from esp_cli.config.suite import Suite
from esp_cli.config.vehicle import SCALING_NAMES, Vehicle
from esp_cli.errors import InputError

# --------------------------------------------------------------------------- settings

_SCALE = float(os.environ.get("ESP_FUZZ_EXAMPLES", "1"))
_RANDOM = os.environ.get("ESP_FUZZ_RANDOM", "") not in ("", "0")


def fuzz(examples: int) -> settings:
    """Explicit, reproducible settings: a fixed example count, no deadline (the first vehicle check
    loads numba's cache), derandomized and without a database unless ESP_FUZZ_RANDOM is set."""
    return settings(
        max_examples=max(1, int(examples * _SCALE)),
        deadline=None,
        derandomize=not _RANDOM,
        database=None,
        print_blob=True,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much],
    )


# --------------------------------------------------------------------------- seeds

VEHICLES = bundled_dir("vehicles")
MANEUVERS = bundled_dir("maneuvers")

STRAIGHT_BRAKING = """\
name: Straight braking, 100 km/h
type: straight_braking
speed: 100 km/h
driver: {path_follower: {preview: 0.5 s}, speed_control: brake}
pedal: 150 bar
brake_at: 1 s
"""


def _unshared(node):
    """A copy without YAML aliases (the BMW's rear tyre is an alias of the front): a mutation
    then touches one place, and the error names the path that was mutated."""
    if isinstance(node, dict):
        return {k: _unshared(v) for k, v in node.items()}
    if isinstance(node, list):
        return [_unshared(v) for v in node]
    return node


def _short_sources(node):
    """The tree with every source text shortened (the schema only asks for a non-empty text):
    falsifying examples stay readable."""
    if isinstance(node, dict):
        return {k: "s" if k == "source" and isinstance(v, str) else _short_sources(v) for k, v in node.items()}
    if isinstance(node, list):
        return [_short_sources(v) for v in node]
    return node


def _kind(data: dict) -> str:
    if "type" in data:
        return "maneuver"
    if suites.is_suite(data):
        return "suite"
    return "vehicle"


def _load_seeds() -> dict[str, tuple[str, str, dict]]:
    texts = {p.name: p.read_text(encoding="utf-8") for p in sorted(VEHICLES.glob("*.yaml"))}
    texts |= {p.name: p.read_text(encoding="utf-8") for p in sorted(MANEUVERS.glob("*.yaml"))}
    texts["straight_braking.yaml"] = STRAIGHT_BRAKING
    seeds = {}
    for name, text in texts.items():
        data = _short_sources(_unshared(yaml.safe_load(text)))
        seeds[name] = (_kind(data), text, data)
    return seeds


SEEDS = _load_seeds()
SEED_NAMES = sorted(SEEDS)


def _leaves(node, path=()):
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _leaves(value, (*path, key))
    elif isinstance(node, list):
        for k, value in enumerate(node):
            yield from _leaves(value, (*path, k))
    else:
        yield path, node


# values that occur in the bundled files: valid somewhere, so swapping them between keys gets
# past the type checks and into the range and cross-field checks
POOL_VALUES = sorted(
    {v for seed in SEEDS.values() for _, v in _leaves(seed[2]) if isinstance(v, (str, int, float))}, key=repr
)
KEYS = sorted({str(k) for seed in SEEDS.values() for path, _ in _leaves(seed[2]) for k in path if isinstance(k, str)})


def test_the_seeds_cover_every_schema():
    kinds = {kind for kind, _, _ in SEEDS.values()}
    assert kinds == {"vehicle", "maneuver", "suite"}
    types = {data["type"] for kind, _, data in SEEDS.values() if kind == "maneuver"}
    assert types == set(typing.get_args(ManeuverType)), "add a seed for the new maneuver type"


# --------------------------------------------------------------------------- the oracle

_counter = itertools.count()


@pytest.fixture(scope="module")
def workspace(tmp_path_factory) -> Path:
    """A folder beside which the seeds' references resolve: the tyre files and the maneuvers."""
    root = tmp_path_factory.mktemp("fuzz")
    shutil.copytree(VEHICLES / "tyres", root / "tyres")
    for path in MANEUVERS.glob("*.yaml"):
        shutil.copy(path, root / path.name)
    return root


def write(workspace: Path, content: str | bytes) -> Path:
    """A new file per example: load_vehicle caches by path and mtime, which a rewrite within the
    file system's timestamp resolution would not change."""
    path = workspace / f"fuzz_{next(_counter)}.yaml"
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content, encoding="utf-8")
    return path


def run_check(path: Path) -> tuple[int, str]:
    """``esp check PATH`` in-process: (exit code, the line it printed). Any exception other than
    typer's exit propagates and fails the test with its traceback."""
    out, err = io.StringIO(), io.StringIO()
    code = 0
    with redirect_stdout(out), redirect_stderr(err):
        try:
            check([path])
        except typer.Exit as exc:
            code = exc.exit_code
    if code == 0:
        assert err.getvalue() == "", err.getvalue()
        assert out.getvalue().startswith(f"{path}: "), out.getvalue()
        return 0, out.getvalue()
    assert code == 2, f"exit code {code}"
    assert out.getvalue() == ""
    return code, err.getvalue()


_KEY = r"""(?:[\w-]+|'(?:[^'\\]|\\.)*'|"(?:[^"\\]|\\.)*")"""  # a key as the loader writes it
_FIELD = re.compile(rf"^((?:{_KEY}|\[\d+\])(?:\.{_KEY}|\[\d+\])*): (.+)$", re.S)


def parse_errors(message: str, path: Path) -> list[tuple[str, str | None, str]]:
    """(file, field or None, reason) of each line of an ``error:`` message (a file's errors all at
    once, a line each, each ``error: FILE: ...``), asserting their shape."""
    assert "Traceback" not in message
    assert message.endswith("\n"), repr(message)
    lines = message[:-1].split("\n")
    assert all(line.startswith("error: ") for line in lines), repr(message)
    out = [_parse_line(line[len("error: ") :], message, path) for line in lines]
    assert len({where for where, _, _ in out}) == 1, repr(message)  # one file's errors
    return out


def parse_error(message: str, path: Path) -> tuple[str, str | None, str]:
    """(file, field or None, reason) of a one-line ``error:`` message, asserting its shape."""
    assert message.count("\n") == 1, repr(message)
    return parse_errors(message, path)[0]


def _parse_line(body: str, message: str, path: Path) -> tuple[str, str | None, str]:
    if body.startswith(f"{path}: "):
        where, rest = str(path), body[len(f"{path}: ") :]
    else:  # an error in a file the checked one refers to: a maneuver of a suite, a tyre file
        where, sep, rest = body.partition(": ")
        assert sep and where, repr(message)
        assert Path(where).suffix in (".yaml", ".tir") or Path(where).exists(), repr(message)
    match = _FIELD.match(rest)
    field, reason = (match.group(1), match.group(2)) if match else (None, rest)
    assert reason.strip(), repr(message)
    assert "object at 0x" not in reason and "<class " not in reason, repr(message)
    return where, field, reason


def field_name(loc: tuple) -> str:
    """A mutation's path written as the loader writes error locations."""
    return "".join(
        f"[{k}]" if isinstance(k, int) else ("." if i else "") + (k if re.fullmatch(r"[\w-]+", k) else repr(k))
        for i, k in enumerate(loc)
    )


def related(field: str, loc: str) -> bool:
    """One path lies inside the other (a model-level check names the enclosing section)."""
    if field == loc:
        return True
    a, b = sorted((field, loc), key=len)
    return b.startswith(a) and b[len(a)] in ".["


def assert_plan_is_clean(path: Path) -> None:
    """What ``esp run PATH`` does before it simulates: InputError and OSError are reported by it
    with exit code 2 (cli.run catches both); anything else is a traceback."""
    try:
        suites.plan(path)
    except InputError as exc:
        assert exc.path and exc.reason, exc
    except OSError as exc:  # esp run prints "error: FILE: REASON" for these
        assert exc.filename or exc.strerror, exc


# Crashes tolerated while a fix is pending, each pinned by an xfail test: (exception, file, function
# of the innermost frame) -> the test. Only these exact sites are tolerated; a crash elsewhere fails.
KNOWN_CRASHES: dict = {}


def _known_crash(exc: BaseException) -> str | None:
    frame = traceback.extract_tb(exc.__traceback__)[-1]
    return KNOWN_CRASHES.get((type(exc), Path(frame.filename).name, frame.name))


NOT_A_SCHEMA = "neither a vehicle, a maneuver nor a suite file"
DISPATCH_KEYS = ("type", "maneuvers", "geometry", "masses")  # how esp check tells the kinds apart


def assert_clean(path: Path, kind: str | None = None, loc: tuple | None = None) -> None:
    """The whole property: a summary line or one clean error; with ``loc`` (the one path that was
    mutated) the error names that field, a section around it, or its key in the reason."""
    try:
        code, message = run_check(path)
    except (ZeroDivisionError, OverflowError) as exc:
        if _known_crash(exc) is None:
            raise
        event(f"known bug: {_known_crash(exc)}")
        return
    event(f"{kind}: {'accepted' if code == 0 else 'error'}")  # see pytest --hypothesis-show-statistics
    if code == 0:
        if kind in ("maneuver", "suite"):
            assert_plan_is_clean(path)
        elif kind == "vehicle":  # a lane change on it: the course from its width, the driver's gain
            try:
                suites.plan(MANEUVERS / "iso3888_1_100kmh.yaml", vehicle=str(path))
            except InputError as exc:
                assert exc.path and exc.reason, exc
        return
    errors = parse_errors(message, path)
    where, field, reason = errors[0]
    if loc is None or where != str(path) or loc[:1] == ("type",):
        return  # another file's error, or a maneuver of another type: any field may be first
    if reason == NOT_A_SCHEMA and loc[0] in DISPATCH_KEYS:
        return  # the key that tells the kind of file is gone (see the suite test below)
    mutated = field_name(loc)
    keys = [str(k) for k in loc if isinstance(k, str)]
    # some line names the mutated field (or, a whole-file check or a YAML-level error, its key)
    assert any(
        related(field, mutated) if field is not None else any(k in reason for k in keys) for _, field, reason in errors
    ), f"mutated {mutated}, no error names it: {message}"


# --------------------------------------------------------------------------- strategies


def _field_spec(info) -> tuple[str | None, list[float]]:
    """(unit description, bounds) of a schema field: 'SI unit: m', 'list, SI unit: 1', 'rows of [...]'."""
    found: list = [info]
    stack = [info.annotation]
    while stack:
        node = stack.pop()
        found += list(getattr(node, "__metadata__", ()))
        stack += list(typing.get_args(node))
    description, bounds = None, []
    for item in found:
        description = description or getattr(item, "description", None)
        for meta in [item, *getattr(item, "metadata", [])]:
            bounds += [getattr(meta, k) for k in ("gt", "ge", "lt", "le") if getattr(meta, k, None) is not None]
    return description, bounds


def _submodels(annotation) -> list[type[BaseModel]]:
    stack, out = [annotation], []
    while stack:
        node = stack.pop()
        if isinstance(node, type) and issubclass(node, BaseModel):
            out.append(node)
        stack += list(typing.get_args(node))
    return out


ROOTS = {"vehicle": Vehicle, "maneuver": Maneuver, "suite": Suite}
FIELD_SPECS: dict[str, tuple[str | None, list[float]]] = {}
_todo, _done = list(ROOTS.values()), set()
while _todo:
    _model = _todo.pop()
    if _model in _done:
        continue
    _done.add(_model)
    for _name, _info in _model.model_fields.items():
        _desc, _bounds = _field_spec(_info)
        if _desc is not None or _name not in FIELD_SPECS:
            FIELD_SPECS[_name] = (_desc, sorted({*FIELD_SPECS.get(_name, (None, []))[1], *_bounds}))
        _todo += _submodels(_info.annotation)
KEYS = sorted({*KEYS, *FIELD_SPECS, *SCALING_NAMES})


def model_at(kind: str, path: tuple) -> type[BaseModel] | None:
    """The schema model that reads the mapping at ``path`` of a file of ``kind`` (None: not a model)."""
    model = ROOTS[kind]
    for key in path:
        if isinstance(key, int):
            continue  # an item of a list of models
        info = model.model_fields.get(key)
        models = _submodels(info.annotation) if info is not None else []
        if not models:
            return None
        model = models[0]
    return model


UNITS = sorted({u for table in units._TABLE.values() for u in table if u}) + [
    "furlongs", "A", "m/s^3", "deg/s²", "N·m", "kN*m", "Nm", "kg m²", "°", "K", "m m", "1/m", "\t",
]  # fmt: skip
NUMBER_TEXT = st.one_of(
    st.floats().map(repr),
    st.integers().map(str),
    st.sampled_from(["nan", "inf", "-inf", "1e999", "-1e999", "1e-400", "9" * 400, "0", "-0", ".5", "5.", "+3"]),
    st.sampled_from(["--3", "0x10", "1_000", "1,5", "١٢", "½", "1e", "e5", "", " "]),
)
QUANTITY_TEXT = st.builds(
    lambda n, sep, u: f"{n}{sep}{u}", NUMBER_TEXT, st.sampled_from(["", " ", "  "]), st.sampled_from(UNITS)
)
SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(),
    st.sampled_from([0, -1, 2**63, 10**30, 10**400, -(10**400)]),
    st.floats(),
    st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, -0.0]),
    st.text(max_size=20),
    QUANTITY_TEXT,
    st.sampled_from(POOL_VALUES),
    st.sampled_from(KEYS),
    st.dates(),
)
# the values that break parsers most often, drawn as often as everything else together
NASTY = [
    None, True, 0, -1, -0.0, 10**400, -(10**400), math.nan, math.inf, -math.inf, 5e-324, 1e308,
    "", " ", "nan m", "inf m", "12 furlongs", "-1 m", "1e999 m", "9" * 400, "9" * 400 + " A", "0 A", "-1 A",
    [], {}, [[]], {"value": None}, {"value": "1 m"}, {"value": "1 m", "source": ""}, {"source": "s"},
    "\0", "a\nb", "series", "both",
]  # fmt: skip
VALUES = st.one_of(
    st.sampled_from(NASTY),
    st.recursive(
        SCALARS,
        lambda inner: st.one_of(
            st.lists(inner, max_size=4),
            st.dictionaries(
                st.one_of(st.text(max_size=8), st.sampled_from(["value", "source", *KEYS])), inner, max_size=4
            ),
            st.builds(lambda v, s: {"value": v, "source": s}, inner, st.one_of(st.text(max_size=10), st.none(), inner)),
        ),
        max_leaves=8,
    ),
)
FACTORS = st.one_of(st.sampled_from([0.0, -1.0, 1e-12, 0.5, 2.0, 1e6, 1e300]), st.floats(-1e3, 1e3))


@st.composite
def si_number(draw, bounds: list[float]):
    """A number near the field's bounds (on them, one ulp either side), ordinary or extreme."""
    edges = [x for b in bounds for x in (b, math.nextafter(b, math.inf), math.nextafter(b, -math.inf))]
    return draw(
        st.one_of(
            st.sampled_from(edges or [0.0]),
            st.sampled_from([0.0, -0.0, -1.0, 5e-324, 1e-300, 1e300, -1e300]),
            st.floats(-1e4, 1e4),
            st.integers(-(10**6), 10**6),
        )
    )


@st.composite
def quantity(draw, unit: str, bounds: list[float]):
    """A value of a quantity field written one of the schema's ways: bare SI number, with its SI unit
    or another spelling of the dimension (converted), or as a sourced mapping."""
    x = draw(si_number(bounds))
    spellings = units._TABLE.get(unit, {unit: 1.0})
    form = draw(st.sampled_from(["bare", "si", "other", "sourced"]))
    if form == "bare":
        return x
    if form == "other":
        spelling = draw(st.sampled_from(sorted(spellings)))
        return f"{x / spellings[spelling]!r} {spelling}".strip()
    text = f"{x!r} {unit}"
    return {"value": text, "source": "s"} if form == "sourced" else text


@st.composite
def in_dimension(draw, name: str):
    """A value of the right shape and dimension for field ``name`` (any value if it is no quantity)."""
    description, bounds = FIELD_SPECS.get(name, (None, []))
    if description is None:
        return draw(VALUES)
    if description.startswith("rows of ["):
        row_units = [u.strip() for u in description[len("rows of [") :].split("]")[0].split(",")]
        return draw(st.lists(st.tuples(*[quantity(u, []) for u in row_units]).map(list), max_size=4))
    unit = description.split("SI unit: ", 1)[-1]
    if description.startswith("list"):
        return draw(st.lists(quantity(unit, bounds), max_size=4))
    return draw(quantity(unit, bounds))


# raw YAML that no Python object dumps to
RAW_YAML = [
    "9" * 5000,
    "-" + "9" * 5000,
    "[" * 3000 + "]" * 3000,
    "{a: " * 1000 + "1" + "}" * 1000,
    "&a [*a]",
    "&a {value: *a}",
    "*undefined",
    "!!binary aGVsbG8=",
    "!!set {a, b}",
    "!!omap [a: 1]",
    "!!python/object/apply:os.system [ls]",
    "!!float 1e400",
    "!!float abc",
    "!!bool maybe",
    "!!int 0x7fffffffffffffffffffffffff",
    "2001-13-45",
    "1.0e+400 m",
    "2001-12-14t21:59:43.10-05:00",
    "'unterminated",
    '"\\0"',
    '"a\\x00b"',
    "{",
    "]",
    "- a\n- b",
    "|\n  block",
    "? complex\n: key",
    "\t1",
    "~",
    "<<: {a: 1}",
]
SNIPPETS = st.one_of(
    st.sampled_from(["\t", "\x00", "\x1f", "\x85", "\ufeff", "\u2028", ":", ": ", "- ", "#", "&", "*", "!", "%"]),
    st.sampled_from(["{", "}", "[", "]", "'", '"', "|", ">", "---\n", "...\n", "\n", "\n  ", "\\", "?", ",", "@"]),
    st.text(max_size=5),
)


def _paths(node, path=()):
    yield path, node
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _paths(value, (*path, key))
    elif isinstance(node, list):
        for k, value in enumerate(node):
            yield from _paths(value, (*path, k))


def _get(node, path):
    for key in path:
        node = node[key]
    return node


def _set(node, path, value):
    # a copy: a drawn value may be a shared constant (NASTY's [] and {}), which a later mutation
    # of this example would otherwise change for every example after it (hypothesis then reports
    # a flaky strategy)
    _get(node, path[:-1])[path[-1]] = copy.deepcopy(value)


def _scaled(value, factor: float):
    """The same quantity (same unit, same written form) times ``factor``, or None if not a number."""
    if isinstance(value, dict) and "value" in value:
        inner = _scaled(value["value"], factor)
        return None if inner is None else {**value, "value": inner}
    if isinstance(value, bool):
        return None
    if isinstance(value, (int, float)):
        try:
            return value * factor
        except OverflowError:  # a huge integer times a float
            return None
    if isinstance(value, str):
        match = re.match(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*)$", value)
        if match:
            return f"{float(match.group(1)) * factor!r} {match.group(2)}".strip()
    return None


class _NoAliases(yaml.SafeDumper):
    def ignore_aliases(self, data):
        return True


def dump(data) -> str:
    return yaml.dump(data, Dumper=_NoAliases, allow_unicode=True, sort_keys=False, width=10_000)


OPS = ["delete", "replace", "scale", "scale", "add", "set_field", "set_field", "retype", "resize"]


def _inside(info) -> list[float]:
    """Extreme values that the field's own bounds still allow: the bounds themselves where they are
    inclusive, one ulp inside where not, and huge or tiny magnitudes where a side is open."""
    constraints = {}
    for item in [info, *info.metadata]:
        for k in ("gt", "ge", "lt", "le"):
            if getattr(item, k, None) is not None:
                constraints[k] = getattr(item, k)
    lo = constraints.get("ge", None)
    lo = math.nextafter(constraints["gt"], math.inf) if "gt" in constraints else lo
    hi = constraints.get("le", None)
    hi = math.nextafter(constraints["lt"], -math.inf) if "lt" in constraints else hi
    low = [lo] if lo is not None else [-1e300, -1e6]
    high = [hi] if hi is not None else [1e300, 1e6]
    tiny = [x for x in (5e-324, 1e-300, 1e-9) if (lo is None or x >= lo) and (hi is None or x <= hi)]
    return [*low, *high, *tiny]


EXTREME_FIELDS: dict[str, list[float]] = {}
for _model in _done:
    for _name, _info in _model.model_fields.items():
        _desc, _ = _field_spec(_info)
        if _desc and _desc.startswith("SI unit: "):
            EXTREME_FIELDS[_name] = sorted({*EXTREME_FIELDS.get(_name, []), *_inside(_info)})


def mutate(draw, kind: str, data: dict, ops=None) -> tuple:
    """Apply one mutation to ``data`` in place; returns the path it touched."""
    paths = [p for p, _ in _paths(data) if p]
    dicts = [p for p, v in _paths(data) if isinstance(v, dict)]
    op = draw(st.sampled_from(ops or OPS))
    if op == "extreme":  # stays inside the field's own range: for the cross-field checks and the plant
        fields = [p for p in paths if isinstance(p[-1], str) and p[-1] in EXTREME_FIELDS]
        if fields:
            loc = draw(st.sampled_from(fields))
            _set(data, loc, draw(st.sampled_from(EXTREME_FIELDS[loc[-1]])))
            return loc
        op = "scale"
    if op == "delete" and paths:
        loc = draw(st.sampled_from(paths))
        container = _get(data, loc[:-1])
        del container[loc[-1]]
        return loc[:-1] if isinstance(container, list) else loc  # a list's later items shift
    lists = [p for p, v in _paths(data) if p and isinstance(v, list)]
    if op == "resize" and lists:  # a list cut to no item or one, or its last item repeated
        loc = draw(st.sampled_from(lists))
        items = _get(data, loc)
        _set(data, loc, draw(st.sampled_from([[], items[:1], [*items, *items[-1:]]])))
        return loc
    if op in ("replace", "scale", "retype", "resize") and paths:
        loc = draw(st.sampled_from(paths))
        # the field's own name: above the list index or the 'value' of a sourced mapping
        key = next((k for k in reversed(loc) if isinstance(k, str) and k not in ("value", "source")), None)
        if op in ("replace", "resize"):
            value = draw(VALUES)
        elif op == "retype":
            value = draw(in_dimension(key))
        else:
            value = _scaled(_get(data, loc), draw(FACTORS))
            if value is None:  # not a number: a value of the right kind, or one another key takes
                value = draw(st.one_of(in_dimension(key), st.sampled_from(POOL_VALUES)))
        _set(data, loc, value)
        return loc
    where = draw(st.sampled_from(dicts))
    target = _get(data, where)
    if op == "set_field":  # a field the schema knows at this place, with a value of its dimension
        model = model_at(kind, where)
        names = sorted(model.model_fields) if model else (SCALING_NAMES if where[-1:] == ("scaling",) else KEYS)
        names = names or KEYS  # a model without fields (open_loop: {})
        key = draw(st.sampled_from(names))
        value = draw(st.just(1.0) | in_dimension(key)) if where[-1:] == ("scaling",) else draw(in_dimension(key))
        target[key] = copy.deepcopy(value)
        return (*where, key)
    key = draw(st.one_of(st.sampled_from(KEYS), st.text(min_size=1, max_size=10)).filter(lambda k: k not in target))
    target[key] = copy.deepcopy(draw(VALUES))
    return (*where, key)


@st.composite
def mutated_seed(draw, kinds=("vehicle", "maneuver", "suite"), count: int = 1, ops=None):
    """(kind, YAML text, mutated path or None) of one seed with ``count`` tree mutations (the path
    only for a single one)."""
    name = draw(st.sampled_from([n for n in SEED_NAMES if SEEDS[n][0] in kinds]))
    kind, _, seed = SEEDS[name]
    data = _unshared(seed)
    locs = [mutate(draw, kind, data, ops) for _ in range(count)]
    text = dump(data)
    loc = locs[0] if count == 1 else None
    if loc and any(isinstance(k, str) and not re.fullmatch(r"[\w-]+", k) for k in loc):
        try:  # PyYAML does not round-trip every key ('\x85  ' comes back as '   '): name it only if it does
            _get(yaml.safe_load(text), loc[:-1])[loc[-1]]
        except (KeyError, IndexError, TypeError, yaml.YAMLError):
            loc = None
    return kind, text, loc


@st.composite
def mutated_text(draw):
    """(kind, text) of a seed whose text is truncated, spliced or given a raw YAML value."""
    name = draw(st.sampled_from(SEED_NAMES))
    kind, text, _ = SEEDS[name]
    op = draw(st.sampled_from(["truncate", "insert", "delete", "raw_value", "raw_value", "duplicate_line", "tabs"]))
    if op == "truncate":
        text = text[: draw(st.integers(0, len(text)))]
    elif op == "insert":
        at = draw(st.integers(0, len(text)))
        text = text[:at] + draw(SNIPPETS) + text[at:]
    elif op == "delete":
        a = draw(st.integers(0, len(text)))
        text = text[:a] + text[a + draw(st.integers(1, 40)) :]
    elif op == "raw_value":
        lines = text.splitlines()
        values = [k for k, line in enumerate(lines) if re.match(r"^\s*[\w-]+:\s*\S", line)]
        k = draw(st.sampled_from(values))
        key = lines[k].split(":", 1)[0]
        lines[k] = f"{key}: {draw(st.sampled_from(RAW_YAML))}"
        text = "\n".join(lines) + "\n"
    elif op == "duplicate_line":
        lines = text.splitlines()
        k = draw(st.integers(0, len(lines) - 1))
        lines.insert(draw(st.integers(0, len(lines))), lines[k])
        text = "\n".join(lines) + "\n"
    else:
        text = re.sub(r"^( +)", lambda m: "\t" * draw(st.integers(0, 2)) + m.group(1), text, count=3, flags=re.M)
    return kind, text


# --------------------------------------------------------------------------- properties


def test_every_seed_passes_esp_check(workspace):
    """So that a mutant's error comes from its mutation."""
    for name in SEED_NAMES:
        code, message = run_check(write(workspace, SEEDS[name][1]))
        assert code == 0, message


@fuzz(300)
@given(case=mutated_seed(("vehicle",)))
def test_mutated_vehicle_files_fail_cleanly(workspace, case):
    kind, text, loc = case
    assert_clean(write(workspace, text), kind, loc)


@fuzz(100)
@given(case=mutated_seed(("vehicle",), count=4))
def test_vehicle_files_with_several_mutations_fail_cleanly(workspace, case):
    kind, text, _ = case
    assert_clean(write(workspace, text), kind)


@fuzz(80)
@given(case=mutated_seed(("vehicle",), count=2, ops=["extreme"]))
def test_vehicle_files_with_extreme_values_in_range_fail_cleanly(workspace, case):
    """Values each field allows on its own (1e300 kg, a ratio one ulp above 1): the cross-field
    checks and the plant built from them must still end in a summary or a clean error."""
    kind, text, _ = case
    assert_clean(write(workspace, text), kind)


@fuzz(80)
@given(case=mutated_seed(("maneuver", "suite"), count=2, ops=["extreme"]))
def test_maneuver_and_suite_files_with_extreme_values_in_range_fail_cleanly(workspace, case):
    kind, text, _ = case
    assert_clean(write(workspace, text), kind)


@fuzz(500)
@given(case=mutated_seed(("maneuver",)))
def test_mutated_maneuver_files_fail_cleanly(workspace, case):
    kind, text, loc = case
    assert_clean(write(workspace, text), kind, loc)


@fuzz(200)
@given(case=mutated_seed(("maneuver",), count=3))
def test_maneuver_files_with_several_mutations_fail_cleanly(workspace, case):
    kind, text, _ = case
    assert_clean(write(workspace, text), kind)


@fuzz(150)
@given(case=mutated_seed(("suite",)))
def test_mutated_suite_files_fail_cleanly(workspace, case):
    kind, text, loc = case
    assert_clean(write(workspace, text), kind, loc)


@fuzz(200)
@given(case=mutated_text())
def test_damaged_yaml_text_fails_cleanly(workspace, case):
    kind, text = case
    assert_clean(write(workspace, text), kind)


DOCUMENT_KEYS = st.one_of(st.sampled_from(["type", "maneuvers", "geometry", "masses", *KEYS]), st.text(max_size=8))
DOCUMENTS = st.one_of(
    st.dictionaries(DOCUMENT_KEYS, VALUES, max_size=8),
    st.fixed_dictionaries(
        {"type": st.sampled_from(typing.get_args(ManeuverType))},
        optional={k: VALUES for k in ("name", "speed", "driver")},
    ),
    VALUES,
)


@fuzz(150)
@given(document=DOCUMENTS)
def test_random_yaml_documents_fail_cleanly(workspace, document):
    assert_clean(write(workspace, dump(document)))


@fuzz(100)
@given(content=st.one_of(st.binary(max_size=200), st.text(max_size=200).map(str.encode)))
def test_random_bytes_fail_cleanly(workspace, content):
    assert_clean(write(workspace, content))


# --------------------------------------------------------------------------- end to end

BMW, SIS, TIR, SCALING = (
    "bmw_530i_e60.yaml",
    "sis_80kmh.yaml",
    "tyres/mf61_sample_205-60R15.tir,",
    "scaling: {LMUY: 1.05}",
)
# (seed, text replaced, replacement, field the error names or None, a fragment of its reason); the
# second group pins the bugs this test found and config/ fixed
BAD_FILES = {
    "vehicle_negative_mass": (BMW, "mass: {value: 1655 kg,", "mass: {value: -1 kg,", "masses.mass", "0"),
    "vehicle_unit": (BMW, "{value: 2.888 m,", "{value: 12 furlongs,", "geometry.wheelbase", "unit"),
    "maneuver_nan_speed": (SIS, "speed: 80 km/h", "speed: nan m/s", "speed", "cannot read"),
    "maneuver_unknown_key": ("j_turn_80kmh.yaml", "rate: 500 deg/s", "rate: 500 deg/s\nrat: 1", "rat", "unknown key"),
    "suite_no_maneuver": ("seed_reproduction.yaml", "[iso3888_1_100kmh.yaml,", "[none.yaml,", "maneuvers[0]", "no"),
    "truncated": ("iso3888_1_100kmh.yaml", "course:", "course: [", None, "not valid YAML at line"),
    # fixed: OverflowError from float(int) in units.parse_quantity
    "int_beyond_float": (SIS, "speed: 80 km/h", "speed: " + "9" * 400, "speed", "finite"),
    # fixed: ValueError from PyYAML (Python's 4300-digit limit), RecursionError, bad timestamps and !!bool
    "int_too_long": (SIS, "speed: 80 km/h", "speed: " + "9" * 5000, None, "too many digits"),
    "nested_too_deep": (SIS, "speed: 80 km/h", "speed: " + "[" * 3000, None, "nested too deeply"),
    "bad_date": (SIS, "speed: 80 km/h", "speed: 2001-13-45", None, "month must be in 1..12"),
    "bad_timestamp_tag": (SIS, "speed: 80 km/h", 'speed: !!timestamp "soon"', None, "'soon': not a date (2026-12-24)"),
    "bad_bool": (SIS, "speed: 80 km/h", "speed: !!bool maybe", None, "cannot read bool"),
    # fixed: PyYAML keeps the last of two equal keys silently
    "duplicate_key": (SIS, "speed: 80 km/h", "speed: 80 km/h\nspeed: 10 km/h", None, "duplicate key 'speed'"),
    # fixed: a control character gave a two-line message without line and column
    "control_character": (
        SIS,
        "speed: 80 km/h",
        "speed: 80\x1f km/h",
        None,
        "column 10: unacceptable character #x001f",
    ),
    # fixed: an unknown key with a newline broke the message over two lines
    "newline_key": (SIS, "speed: 80 km/h", 'speed: 80 km/h\n"a\\nb": 1', repr("a\nb"), "unknown key"),
    # fixed: a "\ud800" escape (half a surrogate pair) gave a UnicodeEncodeError traceback at the first write
    "lone_surrogate": (
        SIS,
        "name: Slowly increasing steer (FMVSS 126), 80 km/h",
        'name: "SIS \\ud800"',
        None,
        "line 4, column 7: the escape \\ud800 is half",
    ),
    "surrogate_pair": (
        SIS,
        "name: Slowly increasing steer (FMVSS 126), 80 km/h",
        'name: "SIS \\ud83d\\ude00"',
        None,
        "the escapes \\ud83d\\ude00 are a UTF-16 surrogate pair, which PyYAML does not join: write \\U0001f600",
    ),
    # fixed: ValueError 'embedded null byte' from the tyre file name; a missing file named no field
    "tyre_file_nul": (BMW, TIR, '"a\\0b",', "tyres.front.file", "tyre property file"),
    "tyre_file_missing": (BMW, TIR, "tyres/none.tir,", "tyres.front.file", "no tyre property file"),
    # fixed: ZeroDivisionError for LKY 0; NaN and booleans accepted; an unknown factor blamed on the .tir file
    "scaling_zero": (BMW, SCALING, "scaling: {LKY: 0}", "tyres.front.scaling", "positive"),
    "scaling_nan": (BMW, SCALING, "scaling: {LMUY: .nan}", "tyres.front.scaling.LMUY", "finite"),
    "scaling_bool": (BMW, SCALING, "scaling: {LMUY: true}", "tyres.front.scaling.LMUY", "boolean"),
    "scaling_unknown": (BMW, SCALING, "scaling: {LMUZ: 1}", "tyres.front.scaling", "'LMUZ'"),
}


def _bad_file(workspace: Path, label: str) -> tuple[Path, str | None, str]:
    seed, old, new, field, fragment = BAD_FILES[label]
    text = SEEDS[seed][1]
    assert old in text, (label, old)
    return write(workspace, text.replace(old, new, 1)), field, fragment


@pytest.mark.parametrize("label", sorted(BAD_FILES))
@pytest.mark.parametrize("command", ["check", "run"])
def test_cli_exits_2_with_file_field_and_reason(workspace, tmp_path, command, label):
    path, field, fragment = _bad_file(workspace, label)
    store_dir = tmp_path / "store"
    if command == "check":
        args = ["check", str(path)]
    elif BAD_FILES[label][0] == BMW:  # esp run takes a vehicle by --vehicle
        args = ["run", str(MANEUVERS / "sis_80kmh.yaml"), "--vehicle", str(path), "--store", str(store_dir)]
    else:
        args = ["run", str(path), "--store", str(store_dir)]
    result = CliRunner().invoke(app, args)
    output = result.stdout + result.stderr
    assert result.exit_code == 2, output
    assert isinstance(result.exception, SystemExit), result.exception
    assert "Traceback" not in output
    errors = parse_errors(result.stderr, path)
    assert errors[0][0] == str(path)
    assert any(
        (named == field or (named is not None and field is not None and related(named, field))) and fragment in reason
        for _, named, reason in errors
    ), result.stderr
    assert not store_dir.exists() or not any(store_dir.rglob("*.parquet"))


@fuzz(25)
@given(case=mutated_text())
def test_cli_runner_check_on_damaged_text(workspace, case):
    _, text = case
    path = write(workspace, text)
    result = CliRunner().invoke(app, ["check", str(path)])
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    assert result.exit_code in (0, 2), result.stdout + result.stderr
    if result.exit_code == 2:
        parse_errors(result.stderr, path)


def test_subprocess_check_reports_every_bad_file_without_traceback(workspace):
    """A real process: several bad files at once, each with its line, exit 2 and no traceback."""
    paths = [_bad_file(workspace, label)[0] for label in sorted(BAD_FILES)]
    paths.append(write(workspace, b"\xff\xfe\x00garbage"))
    result = subprocess.run(
        [sys.executable, "-m", "esp_cli", "check", *map(str, paths)], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr + result.stdout
    # each file's errors: consecutive `error: FILE: ...` lines, the files in the order given
    lines = result.stderr.splitlines()
    files = [next(str(p) for p in sorted(paths, key=lambda q: -len(str(q))) if line.startswith(f"error: {p}: "))
             for line in lines]  # fmt: skip
    assert list(dict.fromkeys(files)) == [str(p) for p in paths], result.stderr
    for path in paths:
        assert parse_errors("".join(f"{line}\n" for line in lines if line.startswith(f"error: {path}: ")), path)


def test_a_file_name_that_is_not_utf8_is_refused_by_name(tmp_path):
    """A real process: Linux file names may be any bytes; pyarrow and the store's text columns take
    UTF-8 only (a UnicodeEncodeError traceback at the run's first write, before the check)."""
    vehicle = tmp_path / os.fsdecode(b"car\xff.yaml")
    shutil.copy(VEHICLES / "bmw_530i_e60.yaml", vehicle)
    shutil.copytree(VEHICLES / "tyres", tmp_path / "tyres")
    for args, shown in (
        (["run", "step_steer_iso7401", "--vehicle", str(vehicle), "--store", str(tmp_path / "store")], "car\\xff.yaml"),
        (["run", "step_steer_iso7401", "--store", str(tmp_path / os.fsdecode(b"store\xfe"))], "store\\xfe"),
    ):
        result = subprocess.run([sys.executable, "-m", "esp_cli", *args], capture_output=True, timeout=120)
        stderr = result.stderr.decode("utf-8")
        assert result.returncode == 2, stderr
        assert "Traceback" not in stderr
        assert re.search(rf"^error: \S*{re.escape(shown)}: is not UTF-8 text", stderr, re.M), stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([vehicle.name, "tyres"])  # no store made
    # ASCII arguments in a folder whose name is not UTF-8: the resolved paths are refused
    folder = tmp_path / os.fsdecode(b"cars\xfd")
    folder.mkdir()
    shutil.copy(VEHICLES / "bmw_530i_e60.yaml", folder / "car.yaml")
    shutil.copytree(VEHICLES / "tyres", folder / "tyres")
    command = [sys.executable, "-m", "esp_cli", "run", "step_steer_iso7401", "--vehicle", "car.yaml", "--store", "st"]
    result = subprocess.run(command, capture_output=True, timeout=120, cwd=folder)
    stderr = result.stderr.decode("utf-8")
    assert result.returncode == 2 and "Traceback" not in stderr, stderr
    assert re.search(r"^error: \S*cars\\xfd/car\.yaml: is not UTF-8 text", stderr, re.M), stderr
    assert sorted(p.name for p in folder.iterdir()) == ["car.yaml", "tyres"]
    command = [sys.executable, "-m", "esp_cli", "run", "step_steer_iso7401", "--store", "st"]  # bundled car
    result = subprocess.run(command, capture_output=True, timeout=120, cwd=folder)
    stderr = result.stderr.decode("utf-8")
    assert result.returncode == 2 and re.search(r"cars\\xfd/st: --store: is not UTF-8 text", stderr), stderr
    assert sorted(p.name for p in folder.iterdir()) == ["car.yaml", "tyres"]


def test_the_arguments_checked_are_the_ones_parsed(monkeypatch):
    """app([...]) from a script checks its own arguments, not the script's sys.argv."""
    monkeypatch.setattr(sys, "argv", ["script", os.fsdecode(b"own\xff")])
    assert CliRunner().invoke(app, ["list", "variants"]).exit_code == 0
    result = CliRunner().invoke(app, ["check", os.fsdecode(b"car\xff.yaml")])
    assert result.exit_code == 2 and "car\\xff.yaml: is not UTF-8 text" in result.stderr, result.stderr


# --------------------------------------------------------------------------- bugs found here, fixed


def _expect_clean_error(workspace: Path, text: str, field: str | None) -> None:
    path = write(workspace, text)
    code, message = run_check(path)
    assert code == 2, f"accepted: {message}"
    (where, named, _), *_ = parse_errors(message, path)
    assert where == str(path)
    if field is not None:
        assert named is not None and related(named, field), message


def _edited(seed: str, old: str, new: str) -> str:
    text = SEEDS[seed][1]
    assert old in text, (seed, old)
    return text.replace(old, new, 1)


@pytest.mark.parametrize("key", ["amplitude", "amplitudes"])
def test_an_infinite_multiple_of_a_is_refused(workspace, key):
    value = "9" * 400 + " A"
    if key == "amplitude":
        text = _edited("fishhook_50mph.yaml", "amplitude: 6.5 A", f"amplitude: {value}")
    else:
        text = _edited("swd_fmvss126.yaml", "amplitudes: series", f"amplitudes: ['{value}']")
    _expect_clean_error(workspace, text, key)


@pytest.mark.parametrize(("key", "value"), [("speed", "[1000 km/h]"), ("mu", "[50]"), ("preview", "[100 s]")])
def test_suite_grids_keep_the_maneuver_limits(workspace, key, value):
    text = SEEDS["swd_all_vehicles.yaml"][1] if key != "preview" else SEEDS["iso3888_1_preview_speed.yaml"][1]
    text = re.sub(rf"^{key}:.*$", "", text, flags=re.M) + f"{key}: {value}\n"
    _expect_clean_error(workspace, text, key)


@pytest.mark.parametrize("key", ["maneuvers", "vehicles"])
def test_a_suite_entry_longer_than_255_bytes_is_a_clean_error(workspace, key):
    text = re.sub(rf"^{key}:.*$", f"{key}: [{'a' * 300}]", SEEDS["swd_all_vehicles.yaml"][1], flags=re.M)
    _expect_clean_error(workspace, text, f"{key}[0]")


def test_a_suite_without_maneuvers_names_the_field(workspace):
    text = re.sub(r"^maneuvers:.*$", "", SEEDS["swd_all_vehicles.yaml"][1], flags=re.M)
    path = write(workspace, text)
    code, message = run_check(path)
    assert code == 2 and "maneuvers" in message, message


def test_a_mass_the_tyres_cannot_carry_is_refused(workspace):
    text = _edited("bmw_530i_e60.yaml", "mass: {value: 1655 kg,", "mass: {value: 1e300 kg,")
    _expect_clean_error(workspace, text, "masses.mass")


def test_a_huge_rolling_radius_is_refused(workspace):
    text = _edited("bmw_530i_e60.yaml", "rolling_radius: {value: 0.318 m,", "rolling_radius: {value: 1e300 m,")
    _expect_clean_error(workspace, text, "tyres.front.rolling_radius")


def test_a_compliance_that_reverses_the_axle_is_refused(workspace):
    text = _edited(
        "bmw_530i_e60.yaml", "compliance_front: {value: 0.2 deg/kN,", "compliance_front: {value: -1e-4 rad/N,"
    )
    _expect_clean_error(workspace, text, "steering.compliance_front")

"""Data flows down (DESIGN §6): a module imports only modules of its own layer or below, never a
higher one, and the report and the configuration import only what their rooms allow. Every
``import`` of every module in the package is read (lazy imports inside functions too) with
``ast``, resolved to the module it names, and checked against the layers listed here."""

from __future__ import annotations

import ast
import re
import shutil
from pathlib import Path

import esp_cli

PACKAGE = Path(esp_cli.__file__).parent

# Lowest first. A module's layer is that of the longest prefix listed.
LAYERS: list[tuple[str, ...]] = [
    # 0: foundations, importing no numerics of the project ("esp_cli" itself: its version)
    ("esp_cli", "esp_cli.errors", "esp_cli.constants", "esp_cli.jit", "esp_cli.fastmath", "esp_cli.kpi",
     "esp_cli.contract", "esp_cli.bundled", "esp_cli.processes"),
    # 1: the schemas
    ("esp_cli.config",),
    # 2: the models: plant, ESP, sensors, driver, road, signals and courses of the maneuvers, the table's format
    ("esp_cli.vehicle", "esp_cli.esp", "esp_cli.driver", "esp_cli.road", "esp_cli.desired_table", "esp_cli.sensors",
     "esp_cli.maneuvers.signals", "esp_cli.maneuvers.courses", "esp_cli.maneuvers"),
    # 3: loops around the models, metrics of a trace, calibration, the store
    ("esp_cli.simulate", "esp_cli.characteristics", "esp_cli.metrics", "esp_cli.calibration", "esp_cli.store"),
    # 4: maneuver types (setup, orchestration, metrics, KPI columns) and their registry
    ("esp_cli.maneuvers.setup", "esp_cli.maneuvers.registry", "esp_cli.maneuvers.types"),
    # 5: suites: planning, run ids, execution, back ends
    # (esp_cli.tune: the ESP's parameters searched over a suite's runs)
    ("esp_cli.suites", "esp_cli.replay", "esp_cli.export", "esp_cli.schema", "esp_cli.fmu", "esp_cli.tune"),
    # 6: the report
    ("esp_cli.reporting",),
    # 7: the user's doors
    ("esp_cli.api", "esp_cli.cli", "esp_cli.cli_data", "esp_cli.cli_replay", "esp_cli.cli_schema", "esp_cli.cli_store",
     "esp_cli.cli_fmu", "esp_cli.demo", "esp_cli.__main__"),
]  # fmt: skip

# Rooms with a narrower allowance than "anything below", checked over everything a room's modules
# reach through the package (an import of an import counts).
_FOUNDATION = ("esp_cli", "esp_cli.errors", "esp_cli.constants", "esp_cli.kpi", "esp_cli.processes")
ONLY: dict[str, tuple[str, ...]] = {
    # the configuration imports no numerics of the plant, the ESP or anything else above it (the
    # contract's names only: the sensor channels a fault names)
    "esp_cli.config": _FOUNDATION + ("esp_cli.contract", "esp_cli.config"),
    # the report reads the store (and the KPI names) and nothing of the simulation
    "esp_cli.reporting": _FOUNDATION + ("esp_cli.store", "esp_cli.reporting"),
    # the ESP sees the plant only through the neutral contract
    "esp_cli.esp": LAYERS[0] + ("esp_cli.config", "esp_cli.esp", "esp_cli.desired_table"),
}


def _module_name(path: Path, root: Path) -> str:
    parts = path.relative_to(root.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _matches(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


def _in(name: str, prefixes) -> bool:
    # "esp_cli" stands for the package itself only: a module listed nowhere is an error
    return any(name == p if p == "esp_cli" else _matches(name, p) for p in prefixes)


def layer_of(name: str) -> int:
    best, best_len = -1, -1
    for k, prefixes in enumerate(LAYERS):
        for prefix in prefixes:
            if _in(name, (prefix,)) and len(prefix) > best_len:
                best, best_len = k, len(prefix)
    return best


def imports_of(path: Path, root: Path) -> list[tuple[int, str]]:
    """(line, absolute module name) of every esp_cli import in the file."""
    name = _module_name(path, root)
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names if _matches(a.name, "esp_cli")]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if not _matches(target, "esp_cli"):
                continue
            # "from . import store" names a module: check that one
            for alias in node.names:
                candidate = root.parent / f"{target}.{alias.name}".replace(".", "/")
                is_module = candidate.with_suffix(".py").exists() or candidate.is_dir()
                out.append((node.lineno, f"{target}.{alias.name}" if is_module else target))
    return out


def violations(root: Path = PACKAGE) -> list[str]:
    graph: dict[str, list[tuple[int, str]]] = {}
    for path in sorted(root.rglob("*.py")):
        if "bundled" not in path.relative_to(root).parts:
            name = _module_name(path, root)
            # the package's door: `import esp_cli` offers the API through __getattr__, on first use only
            graph[name] = [(n, t) for n, t in imports_of(path, root) if not (name == "esp_cli" and t == "esp_cli.api")]
    found = []
    for name, imports in graph.items():
        mine = layer_of(name)
        assert mine >= 0, f"{name} is in no layer: add it to LAYERS"
        for line, target in imports:
            theirs = layer_of(target)
            if theirs > mine:
                found.append(f"{name}:{line} imports {target} (layer {theirs} above {mine})")
    for room, allowed in ONLY.items():
        for name in (n for n in graph if _matches(n, room)):
            seen, todo = set(), [(line, target, target) for line, target in graph[name]]
            while todo:  # everything the module reaches through the package
                line, first, target = todo.pop()
                if target in seen:
                    continue
                seen.add(target)
                if not _in(target, allowed):
                    via = "" if first == target else f" (through {first})"
                    found.append(f"{name}:{line} reaches {target}{via}, outside its room")
                    continue
                todo += [(line, first, t) for _, t in graph.get(target, [])]
    return found


def test_no_module_imports_a_higher_layer_or_leaves_its_room():
    assert violations() == []


def test_the_check_finds_an_arrow_up_and_a_room_left(tmp_path):
    """The checker itself, on probes added to a copy of the package: the schema importing the
    plant (a higher layer), the report importing the suites (below it, but outside its room), and
    the report reaching the plant through a module the store would import; lawful imports pass."""
    copy = tmp_path / "esp_cli"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__", "bundled"))
    (copy / "config" / "_layer_probe.py").write_text("from ..vehicle import plant\nfrom . import units\n")
    (copy / "reporting" / "_layer_probe.py").write_text("from ..suites import execute\nfrom .. import store\n")
    (copy / "store.py").write_text((copy / "store.py").read_text() + "\nfrom esp_cli import simulate\n")
    found = violations(copy)
    assert "esp_cli.config._layer_probe:1 imports esp_cli.vehicle.plant (layer 2 above 1)" in found
    assert "esp_cli.reporting._layer_probe:1 reaches esp_cli.suites.execute, outside its room" in found
    assert "esp_cli.reporting.compare:247 reaches esp_cli.simulate (through esp_cli.store), outside its room" in [
        re.sub(r":\d+ ", ":247 ", f) for f in found
    ]
    assert not any("config._layer_probe:2" in f for f in found)  # the schema importing its own units
    # the report importing the store is lawful; only what the store now drags in is flagged
    assert [f for f in found if "reporting._layer_probe:2" in f] == [
        "esp_cli.reporting._layer_probe:2 reaches esp_cli.simulate (through esp_cli.store), outside its room"
    ]

"""Data flows down (DESIGN §6): a module imports only modules of its own layer or below, never a
higher one, and the report and the configuration import only what their rooms allow. Every
``import`` of every module in the package is read (lazy imports inside functions too) with
``ast``, resolved to the module it names, and checked against the layers listed here."""

from __future__ import annotations

import ast
from pathlib import Path

import esp_cli

PACKAGE = Path(esp_cli.__file__).parent

# Lowest first. A module's layer is that of the longest prefix listed.
LAYERS: list[tuple[str, ...]] = [
    # 0: foundations, importing no numerics of the project ("esp_cli" itself: its version)
    ("esp_cli", "esp_cli.errors", "esp_cli.constants", "esp_cli.jit", "esp_cli.fastmath", "esp_cli.kpi",
     "esp_cli.contract", "esp_cli.bundled"),
    # 1: the schemas
    ("esp_cli.config",),
    # 2: the models: plant, ESP, driver, road, signals and courses of the maneuvers, the table's format
    ("esp_cli.vehicle", "esp_cli.esp", "esp_cli.driver", "esp_cli.road", "esp_cli.desired_table",
     "esp_cli.maneuvers.signals", "esp_cli.maneuvers.courses", "esp_cli.maneuvers"),
    # 3: loops around the models, metrics of a trace, calibration, the store
    ("esp_cli.simulate", "esp_cli.characteristics", "esp_cli.metrics", "esp_cli.calibration", "esp_cli.store"),
    # 4: maneuver types (setup, orchestration, metrics, KPI columns) and their registry
    ("esp_cli.maneuvers.setup", "esp_cli.maneuvers.registry", "esp_cli.maneuvers.types"),
    # 5: suites: planning, run ids, execution, back ends
    ("esp_cli.suites",),
    # 6: the report
    ("esp_cli.reporting",),
    # 7: the user's doors
    ("esp_cli.api", "esp_cli.cli", "esp_cli.demo", "esp_cli.__main__"),
]  # fmt: skip

# Rooms with a narrower allowance than "anything below".
ONLY: dict[str, tuple[str, ...]] = {
    # the configuration imports no numerics of the plant, the ESP or anything else above it
    "esp_cli.config": LAYERS[0] + LAYERS[1],
    # the report reads the store and nothing of the simulation
    "esp_cli.reporting": LAYERS[0] + ("esp_cli.store", "esp_cli.reporting"),
    # the ESP sees the plant only through the neutral contract
    "esp_cli.esp": LAYERS[0] + LAYERS[1] + ("esp_cli.esp", "esp_cli.desired_table"),
}


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _matches(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


def layer_of(name: str) -> int:
    best, best_len = -1, -1
    for k, prefixes in enumerate(LAYERS):
        for prefix in prefixes:
            # "esp_cli" stands for the package itself only: a module listed nowhere is an error
            hit = name == prefix if prefix == "esp_cli" else _matches(name, prefix)
            if hit and len(prefix) > best_len:
                best, best_len = k, len(prefix)
    return best


def imports_of(path: Path) -> list[tuple[int, str]]:
    """(line, absolute module name) of every esp_cli import in the file."""
    name = _module_name(path)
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
                candidate = f"{target}.{alias.name}"
                is_module = (PACKAGE.parent / candidate.replace(".", "/")).with_suffix(".py").exists() or (
                    PACKAGE.parent / candidate.replace(".", "/")
                ).is_dir()
                out.append((node.lineno, candidate if is_module else target))
    return out


def violations() -> list[str]:
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if "bundled" in path.parts:
            continue
        name = _module_name(path)
        mine = layer_of(name)
        assert mine >= 0, f"{name} is in no layer: add it to LAYERS"
        allowed = next((v for k, v in ONLY.items() if _matches(name, k)), None)
        for line, target in imports_of(path):
            if name == "esp_cli" and target == "esp_cli.api":
                continue  # the package's door: `import esp_cli` offers the API, loaded on first use
            theirs = layer_of(target)
            if theirs > mine:
                found.append(f"{name}:{line} imports {target} (layer {theirs} above {mine})")
            elif allowed is not None and not any(
                target == p if p == "esp_cli" else _matches(target, p) for p in allowed
            ):
                found.append(f"{name}:{line} imports {target}, outside its room")
    return found


def test_no_module_imports_a_higher_layer_or_outside_its_room():
    assert violations() == []


def test_the_check_finds_an_arrow_up_and_a_room_left():
    """The checker itself, on two probes written into the package for the test: the schema
    importing the plant (a higher layer) and the report importing the suites (below it, but
    outside the report's room); the probes' lawful imports are not flagged."""
    probes = {
        PACKAGE / "config" / "_layer_probe.py": "from ..vehicle import plant\nfrom . import units\n",
        PACKAGE / "reporting" / "_layer_probe.py": "from ..suites import execute\nfrom .. import store\n",
    }
    for path, text in probes.items():
        path.write_text(text, encoding="utf-8")
    try:
        found = [f for f in violations() if "_layer_probe" in f]
    finally:
        for path in probes:
            path.unlink()
    assert found == [
        "esp_cli.config._layer_probe:1 imports esp_cli.vehicle.plant (layer 2 above 1)",
        "esp_cli.reporting._layer_probe:1 imports esp_cli.suites.execute, outside its room",
    ]

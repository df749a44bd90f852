"""A real HIL: the plant and the ECU share nothing but CAN frames of the DBC; and the layers.

plant_node and ecu_node may import hevhil's lower layers (shared plumbing) but never each
other, nor the harness or the tools (LAYERS below: every module imports only its own layer
and those below it). The node boundary is checked twice: by walking the source's syntax trees
(a lazy import inside a function is caught as well as one at the top of a module), and by
importing every module of one node in a fresh interpreter and looking for the other in
sys.modules (catches a detour through hevhil, whose in-process harness legitimately wires both
nodes).
"""

from __future__ import annotations

import ast
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FORBIDDEN = {"plant_node": {"ecu_node"}, "ecu_node": {"plant_node"}}


def _dynamic_import_target(node: ast.Call) -> str | None:
    """The literal module name of `importlib.import_module("x")` or `__import__("x")`."""
    func = node.func
    name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", None)
    if name not in {"import_module", "__import__"} or not node.args:
        return None
    first = node.args[0]
    return first.value if isinstance(first, ast.Constant) and isinstance(first.value, str) else None


def imported_packages(source: str, filename: str = "<source>") -> Iterator[tuple[int, str]]:
    """(line, top-level package) of every absolute import, including `importlib.import_module`."""
    for node in ast.walk(ast.parse(source, filename)):
        if isinstance(node, ast.Import):
            modules = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            modules = [node.module]
        elif isinstance(node, ast.Call) and (target := _dynamic_import_target(node)):
            modules = [target]
        else:
            continue
        for module in modules:
            yield node.lineno, module.split(".")[0]


def violations(package: str, root: Path = ROOT) -> list[str]:
    """'file:line imports X' for every import from `package` that crosses the HIL boundary."""
    found = []
    for path in sorted((root / package).rglob("*.py")):
        for line, imported in imported_packages(path.read_text(encoding="utf-8"), str(path)):
            if imported in FORBIDDEN[package]:
                found.append(f"{path.relative_to(root)}:{line} imports {imported}")
    return found


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_no_import_crosses_the_bus_boundary(package: str) -> None:
    assert (ROOT / package).is_dir(), f"{package}/ is missing"
    assert violations(package) == []


LOADED_PACKAGES = """
import importlib, pkgutil, sys
package = importlib.import_module(sys.argv[1])
for module in pkgutil.walk_packages(package.__path__, sys.argv[1] + "."):
    if not module.name.endswith("__main__"):  # importing it would start the node
        importlib.import_module(module.name)
print(" ".join(sorted({name.split(".")[0] for name in sys.modules})))
"""


def loaded_packages(package: str, search_path: Path = ROOT) -> set[str]:
    """Top-level packages in sys.modules after importing every module of `package`."""
    done = subprocess.run([sys.executable, "-c", LOADED_PACKAGES, package], cwd=search_path,
                          capture_output=True, text=True, timeout=60, check=False)
    assert done.returncode == 0, done.stderr
    return set(done.stdout.split())


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_importing_a_node_never_loads_the_other(package: str) -> None:
    loaded = loaded_packages(package)
    assert package in loaded
    assert loaded.isdisjoint(FORBIDDEN[package]), sorted(loaded & FORBIDDEN[package])


def test_the_import_probe_sees_a_submodule_that_loads_the_ecu(tmp_path: Path) -> None:
    (tmp_path / "probe").mkdir()
    (tmp_path / "probe" / "__init__.py").write_text("import hevhil\n", encoding="utf-8")
    (tmp_path / "probe" / "deep.py").write_text("import ecu_node.smc\n", encoding="utf-8")
    assert "ecu_node" in loaded_packages("probe", tmp_path)


@pytest.mark.parametrize(
    "source",
    [
        "import ecu_node",
        "import ecu_node.controllers as c",
        "from ecu_node.smc import Smc",
        "def late():\n    from ecu_node import mode_manager\n",
        "import importlib\nimportlib.import_module('ecu_node.ems')",
        "__import__('ecu_node')",
    ],
)
def test_the_checker_catches_every_form_of_import(tmp_path: Path, source: str) -> None:
    (tmp_path / "plant_node").mkdir()
    (tmp_path / "plant_node" / "model.py").write_text(source, encoding="utf-8")
    assert len(violations("plant_node", tmp_path)) == 1


def test_the_checker_allows_shared_plumbing_and_relative_imports(tmp_path: Path) -> None:
    (tmp_path / "plant_node").mkdir()
    source = "import hevhil.errors\nfrom . import driveline\nfrom .clutch import Clutch\n"
    (tmp_path / "plant_node" / "model.py").write_text(source, encoding="utf-8")
    assert violations("plant_node", tmp_path) == []


# -- the layers: each module imports only its own layer and those below ------------------------
LAYERS: dict[str, tuple[str, ...]] = {
    "base": ("hevhil", "hevhil.errors", "hevhil.paths", "hevhil.console", "hevhil.schema",
             "hevhil.schemas", "hevhil.config"),
    "can I/O and the contract": (
        "hevhil.bus", "hevhil.multicast_scope", "hevhil.udp_filter", "hevhil.inbox",
        "hevhil.dbc", "hevhil.layout", "hevhil.codec", "hevhil.receiver", "hevhil.recording",
        "hevhil.busload", "hevhil.clock", "hevhil.uds"),
    "node runtime": ("hevhil.nodes", "hevhil.node_cli", "hevhil.drive_cycle",
                     "hevhil.inject_plan", "hevhil.trace", "hevhil.metrics"),
    "nodes": ("plant_node", "ecu_node"),
    "harness": ("hevhil.link", "hevhil.faultlink", "hevhil.simulate", "hevhil.supervisor",
                "hevhil.runner"),
    "tools": ("hevhil.cli", "hevhil.monitor", "hevhil.monitor_state", "hevhil.dump",
              "hevhil.inject", "hevhil.report", "hevhil.plots", "hevhil.paper",
              "hevhil.logtrace", "hevhil.sweep", "hevhil.sweep_plan", "hevhil.sweep_run",
              "hevhil.sweep_report", "hevhil.diag", "hevhil.dashboard"),
}
RANK = {name: rank for rank, names in enumerate(LAYERS.values()) for name in names}


def layer_of(module: str) -> int | None:
    """The rank of `module`'s layer (the longest listed prefix), None outside the project."""
    parts = module.split(".")
    for end in range(len(parts), 0, -1):
        rank = RANK.get(".".join(parts[:end]))
        if rank is not None:
            return rank
    return None


def imported_modules(source: str, filename: str) -> Iterator[tuple[int, str]]:
    """(line, full dotted module) of every absolute import, lazy ones included."""
    for node in ast.walk(ast.parse(source, filename)):
        if isinstance(node, ast.Import):
            yield from ((node.lineno, alias.name) for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            # `from hevhil import runner` imports hevhil.runner; `from hevhil.dbc import Dbc`
            # names hevhil.dbc.Dbc, whose longest listed prefix is hevhil.dbc
            yield from ((node.lineno, f"{node.module}.{alias.name}") for alias in node.names)
        elif isinstance(node, ast.Call) and (target := _dynamic_import_target(node)):
            yield node.lineno, target


def layer_violations(root: Path = ROOT) -> list[str]:
    """'file:line: X (layer) imports Y (a higher layer)' for every import that goes up."""
    found = []
    for package in ("hevhil", "plant_node", "ecu_node"):
        for path in sorted((root / package).rglob("*.py")):
            module = ".".join(path.relative_to(root).with_suffix("").parts)
            module = module.removesuffix(".__init__").removesuffix(".__main__")
            own = layer_of(module)
            assert own is not None, f"{module} is in no layer: add it to LAYERS"
            for line, imported in imported_modules(path.read_text(encoding="utf-8"), str(path)):
                rank = layer_of(imported)
                if rank is not None and rank > own:
                    found.append(f"{path.relative_to(root)}:{line}: {module} imports {imported}")
    return found


def test_every_module_imports_only_its_layer_and_those_below() -> None:
    assert layer_violations() == []


@pytest.mark.parametrize(("source", "imported"), [
    ("def late():\n    from hevhil.simulate import simulate\n", "hevhil.simulate.simulate"),
    ("from hevhil import runner\n", "hevhil.runner"),
    ("import hevhil.cli\n", "hevhil.cli"),
])
def test_the_layer_check_catches_a_node_that_imports_the_harness(
        tmp_path: Path, source: str, imported: str) -> None:
    for package in ("hevhil", "plant_node", "ecu_node"):
        (tmp_path / package).mkdir()
    (tmp_path / "plant_node" / "node.py").write_text(source, encoding="utf-8")
    (line,) = layer_violations(tmp_path)
    assert line.startswith("plant_node/node.py:") and line.endswith(f"imports {imported}")

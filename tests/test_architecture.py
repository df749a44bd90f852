"""A real HIL: the plant and the ECU share nothing but CAN frames of the DBC; and the layers.

The packages are layers (LAYERS, lowest first): a module imports only its own layer and those
below it, never one above; plant_node and ecu_node, one layer, never import each other. Both
directions are checked:

- statically, by walking every module's syntax tree: a lazy import inside a function, a
  relative import and `importlib.import_module("x")` are all seen; a dynamic import whose name
  is not a literal is refused unless ALLOWED_DYNAMIC says why it cannot climb;
- at run time, by importing every module of a layer in a fresh interpreter and looking in
  sys.modules for anything of a higher layer (or of the other node), which catches a detour
  the syntax cannot show.

Each check is shown to fail on a tiny tree that breaks the rule.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("hevhil", "plant_node", "ecu_node", "benchmarks")
LAYERS: dict[str, tuple[str, ...]] = {
    "base": ("hevhil", "hevhil.errors", "hevhil.console", "hevhil.compiled", "hevhil.numeric"),
    "config": ("hevhil.config",),
    "can I/O and the DBC contract": ("hevhil.protocol", "hevhil.canio"),
    "node runtime": ("hevhil.runtime",),
    "nodes": ("plant_node", "ecu_node"),
    "harness": ("hevhil.harness",),
    "analysis": ("hevhil.analysis",),
    "tools": ("hevhil.tools", "hevhil.cli"),
    "benchmarks": ("benchmarks",),
}
RANK = {name: rank for rank, names in enumerate(LAYERS.values()) for name in names}
APART = {"plant_node": "ecu_node", "ecu_node": "plant_node"}  # one layer, never each other
# dynamic imports whose module name is computed, and why they cannot import a higher layer
ALLOWED_DYNAMIC = {
    "hevhil/cli.py": "the top layer importing its own tools (hevhil.tools.NAME)",
    "hevhil/canio/bus.py": "python-can's backend class by python-can's own registry",
}


def layer_of(module: str) -> int | None:
    """The rank of `module`'s layer (its longest listed prefix), None outside the project."""
    parts = module.split(".")
    for end in range(len(parts), 0, -1):
        rank = RANK.get(".".join(parts[:end]))
        if rank is not None:
            return rank
    return None


def module_name(path: Path, root: Path) -> str:
    """The dotted name of the module at `path` (a package by its own name)."""
    name = ".".join(path.relative_to(root).with_suffix("").parts)
    return name.removesuffix(".__init__").removesuffix(".__main__")


def _dynamic_target(node: ast.Call) -> ast.expr | None:
    """The first argument of `importlib.import_module(...)` or `__import__(...)`."""
    func = node.func
    name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", None)
    if name in {"import_module", "__import__"} and node.args:
        return node.args[0]
    return None


def _absolute(node: ast.ImportFrom, package: str) -> str:
    """The module `from ...x import y` names, resolved against `package`."""
    if not node.level:
        return node.module or ""
    base = package.split(".")[: len(package.split(".")) - node.level + 1]
    return ".".join([*base, node.module] if node.module else base)


def imported_modules(source: str, filename: str, package: str) -> Iterator[tuple[int, str]]:
    """(line, dotted module) of every import, lazy and relative ones included; a dynamic
    import whose name is not a literal yields '?'."""
    for node in ast.walk(ast.parse(source, filename)):
        if isinstance(node, ast.Import):
            yield from ((node.lineno, alias.name) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            # `from hevhil.harness import runner` imports hevhil.harness.runner;
            # `from hevhil.protocol.dbc import Dbc` names hevhil.protocol.dbc.Dbc
            module = _absolute(node, package)
            yield from ((node.lineno, f"{module}.{alias.name}") for alias in node.names)
        elif isinstance(node, ast.Call) and (target := _dynamic_target(node)) is not None:
            literal = isinstance(target, ast.Constant) and isinstance(target.value, str)
            yield node.lineno, str(target.value) if literal else "?"  # type: ignore[attr-defined]


def _own_package(path: Path, root: Path) -> str:
    """The package a module's relative imports start from."""
    name = module_name(path, root)
    return name if path.name == "__init__.py" else name.rpartition(".")[0] or name


def layer_violations(root: Path = ROOT) -> list[str]:
    """'file:line: X imports Y (...)' for every import that climbs or crosses to the other node."""
    found = []
    for path in sorted(p for package in PACKAGES for p in (root / package).rglob("*.py")):
        module, where = module_name(path, root), path.relative_to(root).as_posix()
        own = layer_of(module)
        assert own is not None, f"{module} is in no layer: add its package to LAYERS"
        source = path.read_text(encoding="utf-8")
        for line, imported in imported_modules(source, where, _own_package(path, root)):
            if imported == "?":
                if where not in ALLOWED_DYNAMIC:
                    found.append(f"{where}:{line}: {module} imports a computed module name")
                continue
            rank = layer_of(imported)
            if rank is not None and rank > own:
                found.append(f"{where}:{line}: {module} imports {imported} (a higher layer)")
            if imported.split(".")[0] == APART.get(module.split(".")[0]):
                found.append(f"{where}:{line}: {module} imports {imported} (the other node)")
    return found


def test_every_module_imports_only_its_layer_and_those_below() -> None:
    assert layer_violations() == []


def test_every_package_of_the_tree_is_in_a_layer() -> None:
    """A new package must take its place in LAYERS (layer_violations asserts each module)."""
    listed = {name.split(".")[1] for name in RANK if name.startswith("hevhil.")}
    present = {p.stem for p in (ROOT / "hevhil").iterdir()
               if (p.suffix == ".py" or (p / "__init__.py").is_file()) and p.stem != "__init__"}
    assert present == listed


def _tree(tmp_path: Path, files: dict[str, str]) -> Path:
    """A fake project tree: every package of PACKAGES, plus `files` (path -> source)."""
    for package in PACKAGES:
        (tmp_path / package).mkdir()
        (tmp_path / package / "__init__.py").write_text("", encoding="utf-8")
    for name, source in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(source, encoding="utf-8")
    return tmp_path


@pytest.mark.parametrize(("source", "imported"), [
    ("def late():\n    from hevhil.harness.simulate import simulate\n",
     "hevhil.harness.simulate.simulate"),
    ("from hevhil.harness import runner\n", "hevhil.harness.runner"),
    ("import hevhil.cli\n", "hevhil.cli"),
    ("import hevhil.tools.monitor as m\n", "hevhil.tools.monitor"),
    ("import importlib\nimportlib.import_module('hevhil.harness.link')\n", "hevhil.harness.link"),
    ("__import__('hevhil.analysis.paper')\n", "hevhil.analysis.paper"),
])
def test_the_layer_check_catches_a_node_that_imports_the_harness(
        tmp_path: Path, source: str, imported: str) -> None:
    root = _tree(tmp_path, {"plant_node/node.py": source})
    (line,) = layer_violations(root)
    assert line.startswith("plant_node/node.py:")
    assert line.endswith(f"imports {imported} (a higher layer)")


@pytest.mark.parametrize("source", [
    "import ecu_node", "from ecu_node.smc import Smc",
    "def late():\n    from ecu_node import mode_manager\n",
    "import importlib\nimportlib.import_module('ecu_node.ems')",
])
def test_the_layer_check_catches_a_node_that_imports_the_other(tmp_path: Path,
                                                                source: str) -> None:
    root = _tree(tmp_path, {"plant_node/model.py": source})
    (line,) = layer_violations(root)
    assert line.endswith("(the other node)")


@pytest.mark.parametrize(("name", "source"), [
    ("hevhil/runtime/nodes.py", "from ..harness import runner\n"),
    ("hevhil/protocol/dbc.py", "from hevhil.runtime import clock\n"),
    ("hevhil/config/__init__.py", "from ..protocol.dbc import load_dbc\n"),
    ("hevhil/harness/link.py", "import importlib\nname = 'x'\nimportlib.import_module(name)\n"),
])
def test_the_layer_check_catches_a_lower_layer_that_climbs(tmp_path: Path, name: str,
                                                           source: str) -> None:
    root = _tree(tmp_path, {name: source})
    (line,) = layer_violations(root)
    assert line.startswith(f"{name}:")


def test_the_layer_check_allows_lower_layers_peers_and_relative_imports(tmp_path: Path) -> None:
    root = _tree(tmp_path, {
        "plant_node/model.py": "import hevhil.errors\nfrom . import driveline\n"
                               "from hevhil.runtime.nodes import start\n",
        "hevhil/tools/report.py": "from .simulate import table\nimport plant_node.plant\n"
                                  "from hevhil.harness import simulate\n",
        "hevhil/protocol/codec.py": "from hevhil.canio import bus\nfrom . import dbc\n",
    })
    assert layer_violations(root) == []


# -- at run time: importing a layer loads nothing above it ------------------------------------
LOADED = """
import importlib, sys
for name in sys.argv[1:]:
    importlib.import_module(name)
print(" ".join(sorted(sys.modules)))
"""


def modules_of(names: tuple[str, ...], root: Path = ROOT) -> list[str]:
    """Every module of the tree inside `names` and of their layer (`hevhil` alone is its
    __init__), __main__ modules aside: importing one would start a node."""
    ranks = {RANK[name] for name in names}
    found = []
    for path in sorted(p for name in names for p in (root / name.split(".")[0]).rglob("*.py")):
        module = module_name(path, root)
        inside = any(module == n or module.startswith(f"{n}.") for n in names)
        if inside and path.stem != "__main__" and layer_of(module) in ranks:
            found.append(module)
    return found


def climbing(names: tuple[str, ...], root: Path = ROOT) -> list[str]:
    """Modules of a higher layer (or of the other node) that importing `names`' layer loaded."""
    done = subprocess.run([sys.executable, "-c", LOADED, *modules_of(names, root)], cwd=root,
                          capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    own = max(RANK[name] for name in names)
    apart = {APART[name] for name in names if name in APART}
    return sorted(module for module in done.stdout.split()
                  if (layer_of(module) or 0) > own or module.split(".")[0] in apart)


@pytest.mark.parametrize("names", [
    *((name,) for name in ("plant_node", "ecu_node")),
    *(names for layer, names in LAYERS.items() if layer not in {"nodes", "benchmarks"}),
], ids=lambda names: "+".join(names))
def test_importing_a_layer_loads_nothing_above_it(names: tuple[str, ...]) -> None:
    assert climbing(names) == []


def test_the_import_probe_sees_a_submodule_that_loads_the_harness(tmp_path: Path) -> None:
    (tmp_path / "plant_node").mkdir()
    (tmp_path / "plant_node" / "__init__.py").write_text("import hevhil\n", encoding="utf-8")
    (tmp_path / "plant_node" / "deep.py").write_text(
        "import hevhil.harness.link\n", encoding="utf-8")
    assert "hevhil.harness.link" in climbing(("plant_node",), tmp_path)

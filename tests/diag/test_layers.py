"""The server belongs to the ECU and the tester to hevhil's tools: neither loads the other, the
server loads nothing of the harness or the tools, and neither needs the diag extra to import."""

from __future__ import annotations

import subprocess
import sys

import pytest

PROBE = """
import importlib, pkgutil, sys
for name in sys.argv[1:]:
    module = importlib.import_module(name)
    for sub in pkgutil.walk_packages(getattr(module, "__path__", []), name + "."):
        importlib.import_module(sub.name)
print(" ".join(sorted(sys.modules)))
"""
TOOLS_AND_HARNESS = {"plant_node", "hevhil.harness", "hevhil.tools"}


def _loaded(*modules: str) -> set[str]:
    done = subprocess.run([sys.executable, "-c", PROBE, *modules], capture_output=True,
                          text=True, timeout=60, check=False)
    assert done.returncode == 0, done.stderr
    return set(done.stdout.split())


@pytest.mark.parametrize("package, forbidden", [
    ("ecu_node.diag", TOOLS_AND_HARNESS | {"udsoncan", "isotp"}),
    ("hevhil.tools.diag", {"ecu_node", "udsoncan", "isotp"}),
])
def test_importing_loads_neither_the_other_side_nor_the_extra(package: str,
                                                               forbidden: set[str]) -> None:
    loaded = _loaded(package)
    assert package in loaded
    assert {name for name in loaded if _within(name, forbidden)} == set()


def _within(module: str, packages: set[str]) -> bool:
    """Whether `module` is one of `packages` or inside one."""
    return any(module == p or module.startswith(f"{p}.") for p in packages)

"""The compiled kernels' cache: keyed on every source their machine code depends on, and filled
ahead of the nodes, saying so when that compiles."""

from __future__ import annotations

import ast
import threading
from pathlib import Path

import pytest

from hevhil.compiled import KERNEL_SOURCES, sources_stamp, stamped_sources
from hevhil.harness import warm

ROOT = Path(__file__).resolve().parents[1]


def _defines_kernels(path: Path) -> bool:
    """Whether a module decorates a function with `jit` (hevhil.compiled's)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    return any(isinstance(d, ast.Name) and d.id == "jit"
               for node in ast.walk(tree) if isinstance(node, ast.FunctionDef)
               for d in node.decorator_list)


def test_every_module_with_kernels_is_in_the_cache_stamp() -> None:
    stamped = set(stamped_sources())
    with_kernels = {p.relative_to(ROOT).as_posix()
                    for package in ("hevhil", "plant_node", "ecu_node")
                    for p in (ROOT / package).rglob("*.py") if _defines_kernels(p)}
    assert with_kernels, "no kernel found: the scan is broken"
    assert with_kernels <= stamped, f"add to KERNEL_SOURCES: {sorted(with_kernels - stamped)}"
    # the constants the kernels take from elsewhere (numba bakes globals in)
    assert "hevhil/protocol/tables.py" in stamped and "ecu_node/params.py" in stamped
    assert all((ROOT / name).exists() for name in KERNEL_SOURCES)
    assert len(sources_stamp()) == 64  # a SHA-256, by content


def test_a_warm_up_that_compiles_says_so_while_it_runs(monkeypatch: pytest.MonkeyPatch) -> None:
    said: list[str] = []
    told = threading.Event()

    def say(line: str) -> None:
        said.append(line)
        told.set()

    def compiling() -> float:
        assert told.wait(10), "the notice never came"
        return 12.0  # seconds it "took"

    monkeypatch.setattr(warm, "warm_up", compiling)
    assert warm.warm_up_saying(say, after_s=0.01) == 12.0
    assert said[0].startswith("compiling the hot path's kernels")
    assert said[1:] == ["kernels compiled in 12 s"]


def test_a_warm_up_from_the_cache_says_nothing(monkeypatch: pytest.MonkeyPatch) -> None:
    said: list[str] = []
    monkeypatch.setattr(warm, "warm_up", lambda: 0.2)
    warm.warm_up_saying(said.append, after_s=60.0)
    assert said == []

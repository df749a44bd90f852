"""The benchmarks' "before": the pure-Python code of a git ref, run from a tree of its own."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from benchmarks import baseline

ROOT = Path(__file__).resolve().parents[1]


def _has_ref(ref: str) -> bool:
    done = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--verify", "--quiet",
                           f"{ref}^{{commit}}"], capture_output=True, check=False)
    return done.returncode == 0


needs_history = pytest.mark.skipif(
    not _has_ref(baseline.BEFORE),
    reason=f"not a git clone with the tag {baseline.BEFORE}: the 'before' figures need it")


@needs_history
def test_the_before_runs_its_own_code_from_its_own_tree(tmp_path: Path) -> None:
    result = baseline.measure(("III",), 0.2, 0.2, tmp_path)
    assert "error" not in result, result
    src = tmp_path / "src"
    assert result["source"] == str(src / "hevhil" / "__init__.py")
    assert not (src / "hevhil" / "compiled.py").exists()  # before the compiled kernels
    assert result["speed"]["in_process"][0]["x_realtime"] > 0
    assert result["lockstep"]["x_realtime"] > 0 and result["ref"] == baseline.BEFORE


def test_a_ref_that_is_not_there_is_one_error_naming_it(tmp_path: Path) -> None:
    result = baseline.measure(("III",), 0.2, 0.2, tmp_path, ref="no-such-ref")
    assert result["error"].startswith("git archive no-such-ref: ")

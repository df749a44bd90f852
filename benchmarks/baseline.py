"""The figures before the compiled hot path, measured in the same run: `speed` and `lockstep`
of the pure-Python code, the git ref BEFORE (a tag of this repository), checked out with
`git archive` into the output folder and run from there, on the same machine minutes apart.

    python -m benchmarks --before REF     # another ref as the "before"

The child runs that tree's own `benchmarks.speed.run` and `benchmarks.hil.lockstep` with only
that tree on PYTHONPATH, so its nodes and its in-process run import its code, not this one's.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tarfile
from pathlib import Path

from benchmarks.procs import ROOT, Child, finish_all

BEFORE = "pure-python"  # the last commit whose hot path was plain Python
# What the child runs inside the old tree: its own benchmarks, its own code.
CHILD = """
import json, sys
from pathlib import Path
import hevhil
from benchmarks import hil, speed
from hevhil.config import load_config
from hevhil.config.paths import default_config_dir
from hevhil.runtime.nodes import jsonable
out, cases, scenario_s, lockstep_s = Path(sys.argv[1]), tuple(sys.argv[2].split(",")), \\
    float(sys.argv[3]), float(sys.argv[4])
config = load_config(default_config_dir())
result = {"source": hevhil.__file__,
          "speed": speed.run(config, cases, scenario_s, out / "recording-before.json"),
          "lockstep": hil.lockstep(lockstep_s, out)}
(out / "before.json").write_text(json.dumps(jsonable(result), indent=2) + "\\n")
"""


def checkout(ref: str, folder: Path) -> Path:
    """The tree of `ref` in `folder`/src (git archive: no worktree left behind)."""
    src = folder / "src"
    src.mkdir(parents=True, exist_ok=True)
    archive = folder / "src.tar"
    done = subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", "-o",
                           str(archive), ref], capture_output=True, text=True, check=False)
    if done.returncode:
        raise RuntimeError(f"git archive {ref}: {done.stderr.strip() or 'failed'} (the "
                           f"'before' figures need this repository's history and its tag)")
    with tarfile.open(archive) as tar:
        tar.extractall(src, filter="data")
    archive.unlink()
    return src


def measure(cases: tuple[str, ...], scenario_s: float, lockstep_s: float, out: Path,
            ref: str = BEFORE) -> dict:
    """`ref`'s in-process speed, ECU step and lockstep, measured now; {"error": ...} if not."""
    try:
        src = checkout(ref, out)
    except (RuntimeError, OSError) as exc:
        return {"error": str(exc)}
    argv = [sys.executable, "-c", CHILD, str(out), ",".join(cases), str(scenario_s),
            str(lockstep_s)]
    env = {**os.environ, "PYTHONPATH": str(src), "PYTHONDONTWRITEBYTECODE": "1"}
    child = Child("before", argv, cwd=src, env=env, log=out / "before.log")
    done = finish_all([child], 600 + 60 * (scenario_s * len(cases) + lockstep_s))[0]
    if done.returncode:
        return {"error": f"exit {done.returncode}: {done.output.strip().splitlines()[-3:]}"}
    result = dict(json.loads((out / "before.json").read_text(encoding="utf-8")))
    result["ref"] = ref
    return result

"""Record the golden trajectories that any speed work on the hot path is held to.

    python tests/golden/record.py            # writes tests/golden/*.npz and lockstep_III.json

Recorded with the pure-Python code before the compiled hot path (commit "golden trajectories
before the compiled hot path"); re-running it after the change rewrites the same files, which
is only right once a difference has been explained. Each case's 30 s scenario in process with
the DBC quantisation: every trace column (T_c_ecu included) and the plant's energy books.
Beside them two shorter runs that exercise the other links: case III behind a faulty link
(6 ms one way, 5 % loss, the sweep's path) and case II without quantisation. The lockstep
case III metrics come from `hevhil run --clock lockstep` over udp_multicast (run it inside
`.ci/host-only` as root).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from hevhil.config import load_config
from hevhil.harness.faultlink import FaultLink
from hevhil.harness.simulate import simulate

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]


def save(name: str, result) -> None:  # noqa: ANN001 - a SimResult
    energy = {f"energy.{k}": np.float64(v) for k, v in result.energy.items()}
    np.savez_compressed(HERE / f"{name}.npz", **result.trace, **energy)


def main() -> int:
    config = load_config(ROOT / "config")
    for case in ("I", "II", "III"):
        save(f"case_{case}", simulate(config, case))
    link = FaultLink.from_default_dbc(delay_ms=6.0, loss=0.05, seed=(7, 1))
    save("faultlink_III", simulate(config, "III", link=link, duration_s=18.0))
    save("direct_II", simulate(config, "II", quantise=False, duration_s=18.0))
    done = subprocess.run([sys.executable, "-m", "hevhil.cli", "run", "--clock", "lockstep",
                           "--case", "III", "--json"], cwd=ROOT, capture_output=True,
                          text=True, check=True)
    summary = json.loads(done.stdout)
    metrics = {k: v for k, v in summary.items() if isinstance(v, (int, float))}
    (HERE / "lockstep_III.json").write_text(json.dumps(metrics, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

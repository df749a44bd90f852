"""The compiled hot path against the golden trajectories recorded before it (record.py).

Every trace column and energy book of the three cases in process, of case III behind a faulty
link and of case II unquantised, to 1e-9 (relative, or absolute near zero); the lockstep case
III metrics of `hevhil run --clock lockstep` over udp_multicast likewise. A difference here is
a change of results: explain it, then re-record (record.py says how).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from hevhil.config import load_config
from hevhil.harness.faultlink import FaultLink
from hevhil.harness.simulate import SimResult, simulate
from hevhil.protocol.tables import ClutchState

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
TOL = 1e-9
UNCOMPILED_S = 14.5  # past case III's slip (13.6-14.0 s) and its lock


@pytest.fixture(scope="module")
def config():  # noqa: ANN201 - the loaded configuration
    return load_config(ROOT / "config")


def assert_golden(name: str, result: SimResult) -> None:
    golden = np.load(HERE / f"{name}.npz")
    for key in golden.files:
        if key.startswith("energy."):
            got = np.float64(result.energy[key.removeprefix("energy.")])
        else:
            got = np.asarray(result.trace[key])
        assert_allclose(got, golden[key], rtol=TOL, atol=TOL, err_msg=f"{name}: {key}")


@pytest.mark.parametrize("case", ["I", "II", "III"])
def test_each_case_in_process_is_its_golden_trace(config, case: str) -> None:  # noqa: ANN001
    assert_golden(f"case_{case}", simulate(config, case))


def test_a_faulty_link_and_an_unquantised_run_are_their_golden_traces(config) -> None:  # noqa: ANN001
    link = FaultLink.from_default_dbc(delay_ms=6.0, loss=0.05, seed=(7, 1))
    assert_golden("faultlink_III", simulate(config, "III", link=link, duration_s=18.0))
    assert_golden("direct_II", simulate(config, "II", quantise=False, duration_s=18.0))


def test_lockstep_case_iii_gives_its_golden_metrics() -> None:
    done = subprocess.run([sys.executable, "-m", "hevhil.cli", "run", "--clock", "lockstep",
                           "--case", "III", "--json"], cwd=ROOT, capture_output=True,
                          text=True, check=True, timeout=240)
    summary = json.loads(done.stdout)
    golden = json.loads((HERE / "lockstep_III.json").read_text())
    for key, value in golden.items():
        assert_allclose(summary[key], value, rtol=TOL, atol=TOL, err_msg=key)


def test_the_same_kernels_uncompiled_give_the_golden_trace(tmp_path: Path) -> None:
    """NUMBA_DISABLE_JIT=1 runs the very sources the compiled code comes from, as Python: the
    debugging mode gives case III's golden trace through the mode change and the slip (the
    first UNCOMPILED_S of it; the uncompiled records are slow, so not the whole run)."""
    out = tmp_path / "uncompiled.npz"
    code = ("import sys, numpy as np; from hevhil.config import load_config; "
            "from hevhil.harness.simulate import simulate; "
            f"r = simulate(load_config('config'), 'III', duration_s={UNCOMPILED_S}); "
            "np.savez(sys.argv[1], **r.trace)")
    subprocess.run([sys.executable, "-c", code, str(out)], cwd=ROOT, check=True, timeout=600,
                   env={**os.environ, "NUMBA_DISABLE_JIT": "1"})
    got, golden = np.load(out), np.load(HERE / "case_III.npz")
    assert got["t"][-1] == pytest.approx(UNCOMPILED_S)
    slipped = got["clutch_state"] == ClutchState.SLIPPING
    assert slipped.any(), "the uncompiled run must reach the slip"
    n = len(got["t"]) - 1  # the last row's T_c_ecu is held from a step the cut run lacks
    for key in got.files:
        assert_allclose(got[key][:n], golden[key][:n], rtol=TOL, atol=TOL, err_msg=key)

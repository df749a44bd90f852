"""The calibration panel over plain HTTP: each request needs the token; a write reaches a
running ECU over UDS (SecurityAccess with the secret file both were given) and reads back; the
ECU's refusals come back in words; without an ECU a request ends in one line within its bound.
Real processes on a bus port and a TCP port of the test's own: the dashboard and a lockstep run.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import pytest

from hevhil.canio.bus import free_udp_port
from hevhil.config import load_config
from hevhil.protocol.dbc import load_dbc
from hevhil.protocol.uds.catalog import build_catalog
from hevhil.tools.diag import ANSWER_S

sys.path.insert(0, str(Path(__file__).resolve().parent))
from live_procs import calibratable_run, dashboard, request, secret_file  # noqa: E402

pytest.importorskip("udsoncan", reason="the calibration panel needs the diag extra")
WRITABLE = [did.name for did in build_catalog(load_dbc()).writable]
CONTROLLERS = load_config().controllers
SIGMA = "smc.sigma"


def split(url: str) -> tuple[str, str]:
    """(the page's base URL, its token) from the URL the dashboard prints."""
    base, _, token = url.partition("?token=")
    return base, token


def test_every_calibration_request_needs_the_token(tmp_path: Path) -> None:
    with dashboard(free_udp_port(), "--control", "--uds-secret-file",
                   str(secret_file(tmp_path))) as (url, child):
        base, token = split(url)
        assert "secret from" in child.wait_for("calibration panel", 0)
        write = {"name": SIGMA, "value": 2.0}
        assert request(base + "api/calibration")[0] == 401
        assert request(base + "api/calibration", token="x" + token)[0] == 403
        assert request(base + "api/calibrate", write)[0] == 401
        assert request(base + "api/calibrate", write, token="wrong")[0] == 403
        status, answer = request(base + "api/calibrate", {"name": SIGMA, "value": "two"},
                                 token=token)
        assert status == 400 and answer["error"] == "calibrate: value: expected a number, " \
                                                    "got 'two'"
        status, answer = request(base + "api/calibrate", {"name": "case", "value": 1},
                                 token=token)
        assert status == 400 and "FD01 case is not writable" in answer["error"]


def test_without_an_ecu_the_panel_says_so_in_one_line_within_its_bound(tmp_path: Path) -> None:
    with dashboard(free_udp_port(), "--control") as (url, _):
        base, token = split(url)
        asked = time.monotonic()
        status, answer = request(base + "api/calibration", token=token)
        took = time.monotonic() - asked
        assert status == 200 and [p["name"] for p in answer["parameters"]] == WRITABLE
        assert all("value" not in p for p in answer["parameters"])
        assert answer["error"].startswith(f"read: no answer from the ECU within {ANSWER_S:g} s")
        assert "\n" not in answer["error"] and took < ANSWER_S + 10, took
        status, answer = request(base + "api/calibrate", {"name": SIGMA, "value": 2.0},
                                 token=token)
        assert status == 502 and "no answer from the ECU" in answer["error"]


def test_a_write_with_the_token_reaches_the_running_ecu_and_reads_back(tmp_path: Path) -> None:
    port, secret = free_udp_port(), secret_file(tmp_path)
    with dashboard(port, "--control", "--uds-secret-file", str(secret)) as (url, _), \
            calibratable_run(port, secret):
        base, token = split(url)
        status, answer = request(base + "api/calibration", token=token)
        assert status == 200 and answer["error"] is None, answer
        values = {p["name"]: p["value"] for p in answer["parameters"]}
        assert list(values) == WRITABLE  # each read from the ECU
        assert values[SIGMA] == pytest.approx(CONTROLLERS.surface.sigma_rad_s)  # as configured
        new_sigma = values[SIGMA] + 0.25
        status, answer = request(base + "api/calibrate", {"name": SIGMA, "value": new_sigma},
                                 token=token)
        assert status == 200 and answer["error"] is None, answer
        assert answer["value"] == pytest.approx(new_sigma) and answer["text"].endswith("rad/s")
        # the ECU's own guard: a gain range whose minimum passes its maximum
        too_high = {"name": "fuzzy_pi.kp_min", "value": values["fuzzy_pi.kp_max"] + 1}
        status, answer = request(base + "api/calibrate", too_high, token=token)
        assert status == 502 and answer["error"] == (
            "write fuzzy_pi.kp_min: the ECU refused WriteDataByIdentifier: request out of range "
            "(NRC 0x31)")
        status, answer = request(base + "api/calibration", token=token)
        after = {p["name"]: p["value"] for p in answer["parameters"]}
        assert after == {**values, SIGMA: pytest.approx(new_sigma)}  # only the accepted write
        refused_without_the_secret(port, tmp_path)


def refused_without_the_secret(port: int, tmp_path: Path) -> None:
    """A second dashboard holding another secret: its key does not unlock the ECU."""
    folder = tmp_path / "other"
    folder.mkdir()
    other = secret_file(folder, b"not the ECU's secret")
    with dashboard(port, "--control", "--uds-secret-file", str(other)) as (url, _):
        base, token = split(url)
        status, answer = request(base + "api/calibrate", {"name": SIGMA, "value": 3.0},
                                 token=token)
        assert status == 502 and answer["error"] == (
            f"write {SIGMA}: the ECU refused SecurityAccess: invalid key (NRC 0x35)")

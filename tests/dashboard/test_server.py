"""The dashboard process over plain HTTP: safe by default, the --control token, bad input as one
line. Real processes on a bus port and a TCP port of the test's own (no browser here)."""

from __future__ import annotations

import signal
import socket
import sys
from pathlib import Path

import pytest

from hevhil import cli
from hevhil.canio.bus import free_udp_port
from hevhil.tools.dashboard import control

sys.path.insert(0, str(Path(__file__).resolve().parent))
from live_procs import dashboard, request  # noqa: E402


def test_token_status_is_401_without_and_403_with_another() -> None:
    assert control.token_status("abc", None, None) == 401
    assert control.token_status("abc", "token abd", None) == 403
    assert control.token_status("abc", None, "abd") == 403
    assert control.token_status("abc", "token abc", None) == 200
    assert control.token_status("abc", "Bearer abc", None) == 200
    assert control.token_status("abc", None, "abc") == 200


def test_read_only_by_default_on_loopback_and_the_view_is_json() -> None:
    with dashboard(free_udp_port()) as (url, child):
        assert url.startswith("http://127.0.0.1:")
        assert "(read-only)" in child.wait_for("serving http", 0)
        status, answer = request(url + "api/run", {"case": "III"})
        assert status == 404 and "--control" in answer["error"]
        for path, body in (("api/calibration", None), ("api/calibrate", {"name": "smc.k"})):
            assert request(url + path, body)[0] == 404  # no calibration panel either
        status, view = request(url + "api/view")
        assert status == 200 and view["frames"] == 0 and len(view["messages"]) == 7
        # the console says why it is silent: what it listens on, and what to start
        reason = child.wait_for("no frame in", 30)
        assert "port=" in reason and "hevhil run --interface udp_multicast" in reason


def test_control_refuses_without_the_token_and_accepts_it_with_it() -> None:
    with dashboard(free_udp_port(), "--control") as (url, _):
        token = url.split("?token=")[1]
        base = url.split("?")[0]
        assert request(base + "api/control")[0] == 401
        assert request(base + "api/control", token="x" + token)[0] == 403
        assert request(base + "api/run", {"case": "III"})[0] == 401
        assert request(base + "api/stop", {}, token="wrong")[0] == 403
        status, answer = request(base + "api/control", token=token)
        assert status == 200 and answer["running"] is False
        assert "flood" in answer["plans"] and "inline_loss" not in answer["plans"]  # bus plans
        status, answer = request(base + "api/run", {"case": "IV"}, token=token)
        assert status == 400 and "case" in answer["error"]  # bad input named


def test_a_missing_extra_is_one_line_naming_it(monkeypatch, capsys) -> None:
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "uvicorn" else real(name, *a))
    assert cli.main(["dashboard"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "hevhil: error: hevhil dashboard needs uvicorn: pip install 'hevhil[dashboard]'"


@pytest.mark.parametrize(("argv", "expected"), [
    (["--host", "my-laptop"], "--host: expected an IP address"),
    (["--port", "70000"], "--port: expected 0..65535, got 70000"),
    (["--control", "--faults", "/nonexistent"], "--faults: /nonexistent: no such folder"),
    (["--dbc", "/nonexistent.dbc"], "/nonexistent.dbc: cannot read DBC"),
    (["--control", "--uds-secret-file", "/nonexistent"],
     "--uds-secret-file /nonexistent: cannot read: No such file or directory"),
])
def test_bad_flags_are_one_line(argv, expected, capsys) -> None:
    assert cli.main(["dashboard", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and expected in err[0]


def test_a_taken_port_is_one_line(capsys) -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert cli.main(["dashboard", "--port", str(port)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"cannot serve on 127.0.0.1:{port}" in err[0]


def test_another_host_only_when_asked_and_with_a_warning() -> None:
    with dashboard(free_udp_port(), "--host", "0.0.0.0") as (url, child):
        assert "warning" in child.wait_for("serving on 0.0.0.0:", 0)
        assert request(url + "api/view")[0] == 200


def test_a_run_started_from_the_page_stops_with_the_dashboard() -> None:
    with dashboard(free_udp_port(), "--control") as (url, child):
        token, base = url.split("?token=")[1], url.split("?")[0]
        status, answer = request(base + "api/run", {"case": "I", "clock": "lockstep",
                                                    "duration": 600, "plan": "flood"},
                                 token=token)
        assert status == 200 and answer["running"] and len(answer["pids"]) == 2  # run + inject
        child.signal(signal.SIGTERM)  # the dashboard stops its runs on the way out
        assert child.wait(30) == 0
    for pid in answer["pids"]:
        assert not Path(f"/proc/{pid}").exists() or "Z" in _state(pid), f"{pid} outlived it"


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return "Z"

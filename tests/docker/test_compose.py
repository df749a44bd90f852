"""`docker compose up` for real: the image, both node containers, their results.

These build an image, so the plain test command does not run them: `.ci/docker-suite`
does (it starts an engine with compose v2 and sets HEVHIL_DOCKER_TESTS=1); set it yourself
to run them against your own engine. Offline CI builds from a local base image and wheel
folder: HEVHIL_BASE_IMAGE (default python:3.12-slim) and HEVHIL_WHEELS (a folder inside the
repository, passed as the Dockerfile's WHEELS).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import uuid
from pathlib import Path

import can
import cantools
import pytest

pytestmark = pytest.mark.docker

REPO = Path(__file__).resolve().parents[2]
DBC = REPO / "dbc" / "hev_powertrain.dbc"
DURATION_S = 6
# Generous bounds: a cold offline build takes about a minute on 2 cores.
BUILD_TIMEOUT_S = 600
RUN_TIMEOUT_S = 180


OPT_IN = "HEVHIL_DOCKER_TESTS"


def _engine_problem() -> str | None:
    """Why docker compose cannot be used here, or None when it can."""
    if os.environ.get(OPT_IN) != "1":
        return (f"they build an image and start containers: .ci/docker-suite runs them "
                f"(or set {OPT_IN}=1 with a Docker engine and compose v2)")
    if shutil.which("docker") is None:
        return "no docker command on PATH"
    for cmd in (["docker", "info"], ["docker", "compose", "version"]):
        try:
            done = subprocess.run(cmd, capture_output=True, text=True, timeout=30)
        except subprocess.TimeoutExpired:
            return f"`{' '.join(cmd)}` did not answer within 30 s"
        if done.returncode != 0:
            return f"`{' '.join(cmd)}` failed: {done.stderr.strip().splitlines()[-1:]}"
    return None


ENGINE_PROBLEM = _engine_problem()
needs_engine = pytest.mark.skipif(
    ENGINE_PROBLEM is not None, reason=f"docker tests not run: {ENGINE_PROBLEM}")


@pytest.fixture(scope="module")
def compose_env() -> dict[str, str]:
    """Environment for `docker compose`: a per-run image tag, base image and wheels."""
    tag = uuid.uuid4().hex[:8]
    env = dict(os.environ)
    env["HEVHIL_IMAGE"] = f"hevhil-test:{tag}"
    env.setdefault("HEVHIL_BASE_IMAGE", "python:3.12-slim")
    env.setdefault("HEVHIL_WHEELS", "")
    # Without --project-name clashes, several runs may share one engine.
    env["COMPOSE_PROJECT_NAME"] = f"hevhil-test-{tag}"
    return env


def _compose(env: dict[str, str], *args: str, timeout: float) -> subprocess.CompletedProcess:
    cmd = ["docker", "compose", "--project-directory", str(REPO), *args]
    return subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def image(compose_env: dict[str, str]):
    """The image, built through the compose file exactly as a user would."""
    built = _compose(compose_env, "build", "plant", timeout=BUILD_TIMEOUT_S)
    assert built.returncode == 0, f"docker compose build failed:\n{built.stdout}\n{built.stderr}"
    yield compose_env["HEVHIL_IMAGE"]
    subprocess.run(
        ["docker", "image", "rm", "-f", compose_env["HEVHIL_IMAGE"]],
        capture_output=True,
        timeout=60,
    )


@needs_engine
def test_image_imports_project(image: str) -> None:
    probe = (
        "import os, shutil, hevhil, plant_node, ecu_node, can, cantools, numpy\n"
        "from hevhil.config.paths import default_config_dir, default_dbc_path\n"
        "import pwd\n"
        "print(os.getuid(), pwd.getpwuid(os.getuid()).pw_name, default_dbc_path().is_file(),\n"
        "      (default_config_dir() / 'scenario.yaml').is_file(), shutil.which('gcc'),\n"
        "      hevhil.__file__.startswith('/opt/venv/'))\n"
    )
    done = subprocess.run(
        ["docker", "run", "--rm", image, "python", "-c", probe],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    uid, user, has_dbc, has_config, gcc, installed = done.stdout.split()
    assert (uid, user) == ("10001", "hevhil"), "the image must run as its non-root user"
    assert has_dbc == "True" and has_config == "True", "DBC/config not resolvable in the image"
    assert gcc == "None", "build tools leaked into the final image"
    assert installed == "True", "the project must be installed in the venv, not run from source"


def _exit_codes(env: dict[str, str]) -> dict[str, int]:
    ps = _compose(env, "ps", "--all", "--format", "json", timeout=60)
    assert ps.returncode == 0, ps.stderr
    # Compose v2 prints one JSON object per line (older releases: one array).
    text = ps.stdout.strip()
    rows = json.loads(text) if text.startswith("[") else [json.loads(x) for x in text.splitlines()]
    return {row["Service"]: row["ExitCode"] for row in rows}


def _frame_ids(log: Path) -> set[int]:
    with can.LogReader(str(log)) as reader:
        return {msg.arbitration_id for msg in reader}


@needs_engine
def test_compose_up_runs_case_iii(image: str, compose_env: dict[str, str], tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    runs.mkdir()
    env = dict(
        compose_env,
        HEVHIL_RUNS=str(runs),
        HEVHIL_CASE="III",
        HEVHIL_CLOCK="realtime",
        HEVHIL_DURATION=str(DURATION_S),
        # A port of our own: another run on this host must not cross-talk.
        HEVHIL_PORT=str(40000 + uuid.uuid4().int % 20000),
    )
    try:
        # --abort-on-container-failure, not --abort-on-container-exit: the latter
        # SIGTERMs whichever node is still in its last milliseconds when the other
        # ends, and a node stopped early rightly exits non-zero. This one stops
        # the survivor only when a node fails, which is what the flag is for here.
        up = _compose(
            env, "up", "--no-build", "--abort-on-container-failure", timeout=RUN_TIMEOUT_S
        )
        print(up.stdout, up.stderr)  # the CI log shows what both containers printed
        codes = _exit_codes(env)
        assert codes == {"plant": 0, "ecu": 0}, f"exit statuses {codes}\n{up.stdout}{up.stderr}"
        assert up.returncode == 0
    finally:
        _compose(env, "down", "--volumes", "--remove-orphans", timeout=120)

    db = cantools.database.load_file(str(DBC))
    sent_by = {
        node: {m.name: m.frame_id for m in db.messages if node in m.senders}
        for node in ("PLANT", "ECU")
    }
    for node, peer, name in (("plant", "ECU", "plant_node"), ("ecu", "PLANT", "ecu_node")):
        summary = json.loads((runs / f"{name}.json").read_text())
        assert (summary["node"], summary["case"], summary["clock"]) == (node, "III", "realtime")
        assert summary["error"] is None, summary["error"]
        # Over the bus: every message the peer sends arrived, and passed the checks.
        received = summary["bus"]["messages"]
        for message in sent_by[peer]:
            assert received.get(message, {}).get("ok", 0) > 0, f"{node} got no good {message}"
        ids = _frame_ids(runs / f"{name}.log")
        assert ids & set(sent_by[peer].values()), f"no {peer} frame in {name}.log"
    plant = json.loads((runs / "plant_node.json").read_text())
    assert plant["simulated_s"] == pytest.approx(DURATION_S), "the plant ended early"


@needs_engine
def test_compose_dashboard_profile_is_published_on_the_hosts_loopback(
        image: str, compose_env: dict[str, str], tmp_path: Path) -> None:
    import socket
    import time
    import urllib.request

    with socket.socket() as probe:  # a free TCP port on the host for the published page
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    env = dict(compose_env, HEVHIL_DASHBOARD_PORT=str(port), HEVHIL_RUNS=str(tmp_path),
               HEVHIL_PORT=str(40000 + uuid.uuid4().int % 20000))
    try:
        up = _compose(env, "--profile", "dashboard", "up", "--no-build", "-d", "dashboard",
                      timeout=RUN_TIMEOUT_S)
        assert up.returncode == 0, up.stderr
        deadline, view = time.monotonic() + 60, None
        while view is None and time.monotonic() < deadline:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/view", timeout=5) as r:
                    view = json.loads(r.read())
            except OSError:
                time.sleep(0.5)  # polling a container that is still starting
        assert view is not None, "the dashboard never answered on the host's loopback"
        assert "interface=eth0" in view["bus"]
        logs = _compose(env, "--profile", "dashboard", "logs", "dashboard", timeout=60).stdout
        assert "warning: serving on 0.0.0.0:8050" in logs
    finally:
        _compose(env, "--profile", "dashboard", "down", "--volumes", "--remove-orphans",
                 timeout=120)

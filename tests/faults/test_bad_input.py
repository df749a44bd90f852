"""Bad input at the edges: one line naming what and where, exit
status 2, no traceback (unless --debug) — for `hevhil run`, `hevhil simulate` and both nodes."""

from __future__ import annotations

import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from ecu_node.__main__ import main as ecu_main
from hevhil.cli import main as hevhil_main
from hevhil.config.paths import default_config_dir
from plant_node.__main__ import main as plant_main

ROOT = Path(__file__).resolve().parents[2]
TOOLS: dict[str, Callable[[list[str]], int]] = {
    "run": lambda argv: hevhil_main(["run", *argv]),
    "simulate": lambda argv: hevhil_main(["simulate", *argv]),
    "plant_node": plant_main,
    "ecu_node": ecu_main,
}
BUS_TOOLS = ("run", "plant_node", "ecu_node")  # simulate has no bus and no --dbc


def config_with(tmp_path: Path, scenario_text: str) -> Path:
    folder = tmp_path / "config"
    shutil.copytree(default_config_dir(), folder)
    (folder / "scenario.yaml").write_text(scenario_text, encoding="utf-8")
    return folder


def one_line(tool: str, argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    """Run `tool` in process; assert exit status 2 and exactly one line on stderr."""
    try:
        code = TOOLS[tool](argv)
    except SystemExit as exc:  # argparse's usage errors
        code = exc.code
    out, err = capsys.readouterr()
    assert code == 2, (out, err)
    assert err.endswith("\n") and err.count("\n") == 1, err
    assert "Traceback" not in err + out
    return err


@pytest.mark.parametrize("tool", TOOLS)
def test_malformed_yaml_names_the_file_and_line(tool, tmp_path, capsys) -> None:
    folder = config_with(tmp_path, "duration_s: [1, 2\n")
    err = one_line(tool, ["--config", str(folder)], capsys)
    assert f"{folder / 'scenario.yaml'}: line" in err and "malformed YAML" in err


@pytest.mark.parametrize("tool", TOOLS)
def test_mistyped_value_names_the_file_and_key(tool, tmp_path, capsys) -> None:
    text = (default_config_dir() / "scenario.yaml").read_text(encoding="utf-8")
    folder = config_with(tmp_path, text.replace("duration_s: 30.0", 'duration_s: "thirty"'))
    err = one_line(tool, ["--config", str(folder)], capsys)
    assert "scenario.yaml: duration_s: expected a number" in err and "'thirty'" in err


@pytest.mark.parametrize("tool", TOOLS)
def test_unknown_case_lists_the_valid_ones(tool, capsys) -> None:
    err = one_line(tool, ["--case", "IV"], capsys)
    assert "--case" in err and "'IV'" in err and "'III'" in err


@pytest.mark.parametrize("tool", BUS_TOOLS)
def test_missing_dbc_names_the_file(tool, tmp_path, capsys) -> None:
    err = one_line(tool, ["--dbc", str(tmp_path / "none.dbc")], capsys)
    assert "none.dbc: cannot read DBC" in err


@pytest.mark.parametrize("tool", BUS_TOOLS)
def test_bus_that_cannot_be_opened_names_interface_and_channel(tool, capsys) -> None:
    err = one_line(tool, ["-i", "socketcan", "-c", "nosuchcan0"], capsys)
    assert "cannot open CAN bus interface=socketcan channel=nosuchcan0" in err


@pytest.mark.parametrize("tool", BUS_TOOLS)
@pytest.mark.parametrize(("argv", "message"), [
    (["--bus-kwargs", "prot=43113"], "--bus-kwargs: udp_multicast takes no prot (it takes fd, "
                                     "hop_limit, port, receive_own_messages)"),
    (["--bus-kwargs", "port=abc"], "cannot open CAN bus interface=udp_multicast"),
    (["--duration", "-3"], "argument --duration: expected seconds > 0, got -3"),
    (["--duration", "0"], "argument --duration: expected seconds > 0, got 0"),
    (["--peer-timeout", "soon"], "argument --peer-timeout: expected seconds, got 'soon'"),
    (["--log", "run.txt"], "run.txt: unknown log format '.txt' (expected one of .log, .asc"),
])
def test_bad_run_flags_stop_before_any_node_starts(tool, argv, message, capsys) -> None:
    err = one_line(tool, ["-i", "udp_multicast", *argv], capsys)
    assert message in err


@pytest.mark.parametrize("tool", BUS_TOOLS)
def test_bad_fault_plan_in_the_config_folder_names_the_file_and_step(tool, tmp_path,
                                                                    capsys) -> None:
    folder = config_with(tmp_path, (default_config_dir() / "scenario.yaml").read_text())
    plan = folder / "faults.yaml"
    plan.write_text("steps:\n  - {at: 1, for: 1, action: flood, id: 5, rate_hz: 10}\n")
    err = one_line(tool, ["--config", str(folder)], capsys)
    assert f"{plan}: steps[0].action: flood is not possible here" in err


def test_a_real_process_prints_no_traceback_and_debug_shows_it(tmp_path) -> None:
    folder = config_with(tmp_path, "duration_s: [1, 2\n")
    argv = [sys.executable, "-m", "plant_node", "--config", str(folder)]
    plain = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert plain.returncode == 2 and plain.stderr.count("\n") == 1
    assert plain.stderr.startswith("plant: error: ") and "Traceback" not in plain.stderr
    debug = subprocess.run([*argv, "--debug"], cwd=ROOT, capture_output=True, text=True,
                           timeout=60)
    assert debug.returncode == 2 and "Traceback" in debug.stderr
    assert debug.stderr.rstrip().splitlines()[-1] == plain.stderr.rstrip()

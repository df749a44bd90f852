"""`hevhil run` forwards every node flag, as typed, and keeps only its own few."""

from __future__ import annotations

from hevhil.cli import build_parser
from hevhil.harness.runner import forwarded
from hevhil.runtime.node_cli import node_parser

NODE_TOKENS = ["-i", "udp_multicast", "--bus-kwargs", "port=5000", "--clock", "realtime",
               "--case", "II", "--config", "config", "--dbc", "dbc/hev_powertrain.dbc",
               "--duration", "3", "--peer-timeout", "7", "--rejoin", "--faults", "plan.yaml",
               "--uds-secret-file", "secret.txt", "-q", "--debug"]
RUN_ONLY = ["--timeout", "60", "--json", "--summary", "run.json", "--log", "run.log"]
SHARED = ("interface", "bus_kwargs", "clock", "case", "config", "dbc", "duration",
          "peer_timeout", "rejoin", "faults", "uds_secret_file", "verbosity", "debug")


def test_every_node_flag_is_forwarded_and_the_runs_own_are_not() -> None:
    tokens = [*NODE_TOKENS[:6], *RUN_ONLY, *NODE_TOKENS[6:]]
    assert forwarded(tokens) == NODE_TOKENS
    assert forwarded(tokens, port=4242)[-2:] == ["--bus-kwargs", "port=4242"]


def test_the_nodes_read_the_forwarded_flags_as_hevhil_run_read_them() -> None:
    run = build_parser().parse_args(["run", *NODE_TOKENS, *RUN_ONLY])
    node = node_parser("plant_node", "").parse_args(forwarded([*NODE_TOKENS, *RUN_ONLY]))
    assert {d: getattr(node, d) for d in SHARED} == {d: getattr(run, d) for d in SHARED}
    assert node.faults is not None and node.rejoin  # the two the runner used to drop
    assert str(node.uds_secret_file) == "secret.txt"


def test_repeat_is_a_node_flag_forwarded_as_typed_and_excludes_duration() -> None:
    tokens = ["--clock", "lockstep", "--repeat", "3", "--summary", "run.json"]
    assert forwarded(tokens) == ["--clock", "lockstep", "--repeat", "3"]
    node = node_parser("ecu_node", "").parse_args(forwarded(tokens))
    assert node.repeat == 3 and node.duration is None

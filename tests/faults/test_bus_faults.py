"""Faults on a running bench: a flood, junk and forged frames, replays and a masquerade from
`hevhil inject`; in-line loss through --faults; a DBC mismatch.

Each test runs the two nodes as real processes on a udp_multicast port of its own. Rates are
measured where they matter, at the receivers: from each node's own frame log (--log), whose
timestamps the kernel put on each datagram as it arrived.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import yaml
from procs import ENDED, node, read
from support.procs import ROOT, bus_flags, child

from hevhil.canio.bus import free_udp_port
from hevhil.canio.recording import read_log
from hevhil.harness.supervisor import Child
from hevhil.protocol.dbc import load_dbc
from hevhil.runtime.node_cli import EXIT_SAFE_STATE

START_S = 60
DBC = load_dbc()
ECU_COMMAND, PLANT_SPEEDS = (DBC.message(n).frame_id for n in ("ECU_Command", "PLANT_Speeds"))
CYCLE_S = DBC.control_period_ns / 1e9


def bench(tmp_path: Path, port: int, duration: str, *extra: str) -> tuple[Child, Child]:
    ecu = node("ecu_node", port, tmp_path / "ecu.json", "--duration", duration,
               "--log", str(tmp_path / "ecu.log"), *extra)
    plant = node("plant_node", port, tmp_path / "plant.json", "--duration", duration,
                 "--log", str(tmp_path / "plant.log"), *extra)
    return ecu, plant


def injector(tmp_path: Path, port: int, plan: str | Path, *extra: str) -> tuple[Child, Path]:
    plan = ROOT / "faults" / plan if isinstance(plan, str) else plan
    out = tmp_path / f"{plan.name}.json"
    return child("hevhil.cli", "inject", *bus_flags(port), "--plan", str(plan),
                 "--summary", str(out), *extra), out


def armed(tmp_path: Path, port: int, plan: str | Path) -> tuple[Child, Path]:
    """An injector listening, its plan's t = 0 the plant's first PLANT_Speeds: however long
    the processes take to start on a busy host, the plan runs inside the run."""
    proc, out = injector(tmp_path, port, plan, "--wait-for", "PLANT_Speeds")
    proc.wait_for("inject: bus", START_S)
    return proc, out


def shifted(tmp_path: Path, plan: str, by_s: float) -> Path:
    """A copy of faults/`plan` with every step `by_s` later (two plans, one after the other)."""
    steps = yaml.safe_load((ROOT / "faults" / plan).read_text(encoding="utf-8"))["steps"]
    target = tmp_path / plan
    target.write_text(yaml.safe_dump({"steps": [{**s, "at": s["at"] + by_s} for s in steps]}),
                      encoding="utf-8")
    return target


def finish(*children: Child, statuses: tuple[int, ...] = ENDED) -> None:
    try:
        for each in children:
            assert each.wait(120) in statuses, each.lines[-8:]
    finally:
        for each in children:
            each.kill()


def rate(log: Path, frame_id: int, start: float, end: float) -> float:
    """Frames of `frame_id` a node received in [start, end) (unix s) over the DBC rate."""
    n = sum(1 for m in read_log(log) if m.is_rx and m.arbitration_id == frame_id
            and start <= m.timestamp < end)
    return n * CYCLE_S / (end - start)


def accounted(sent: int, counts: dict) -> None:
    """Every frame the sender sent and the receiver did not use shows in its counters: a gap
    of up to 2 frames is counted frame by frame (frames_lost), a longer one as one
    WRONGSEQUENCE, which hides 3 or more lost frames and is itself not used."""
    used = sum(counts.get(k, 0) for k in ("initial", "ok", "lost"))
    missing, lost = sent - used, counts.get("frames_lost", 0)
    jumps = counts.get("wrong_sequence", 0)
    assert missing >= 0, counts
    if not jumps and not counts.get("timeout", 0):
        assert missing == lost, f"{missing} frames missing, {lost} counted: {counts}"
    else:
        assert missing >= lost + 4 * jumps, f"{missing} frames missing: {counts}"


@pytest.mark.slow
def test_flood_of_10000_frames_per_s_keeps_the_cyclic_rates_and_the_run_completes(
        tmp_path: Path) -> None:
    port = free_udp_port()
    flooder, out = armed(tmp_path, port, "flood.yaml")
    ecu, plant = bench(tmp_path, port, "7")
    finish(flooder, plant, ecu)
    result = read(out)
    step = result["steps"][0]
    assert step["sent"] == 20_000 and result["send_errors"] == 0
    t0 = result["t0_unix"]  # the plant's first PLANT_Speeds
    start, end = t0 + step["at"], t0 + step["at"] + step["for"]
    # "Their rate": what each receiver got in the same run outside the flood (after the first
    # second of start-up), so a machine that is slow anyway does not pass for a flood's effect.
    for log, frame_id in ((tmp_path / "plant.log", ECU_COMMAND),
                          (tmp_path / "ecu.log", PLANT_SPEEDS)):
        quiet = (rate(log, frame_id, t0 + 1, start) + rate(log, frame_id, end, t0 + 6.5)) / 2
        during = rate(log, frame_id, start, end)
        assert quiet > 0.5, f"{log.name}: only {quiet:.0%} of the DBC rate without a flood"
        assert 0.8 <= during / quiet <= 1.2, (log.name, quiet, during)
    plant_sum, ecu_sum = read(tmp_path / "plant.json"), read(tmp_path / "ecu.json")
    assert plant_sum["plant_steps"] == 7000 and ecu_sum["control_steps"] == 3500
    accounted(ecu_sum["bus"]["sent"]["ECU_Command"], plant_sum["bus"]["messages"]["ECU_Command"])
    accounted(plant_sum["bus"]["sent"]["PLANT_Speeds"], ecu_sum["bus"]["messages"]["PLANT_Speeds"])


@pytest.mark.slow
def test_junk_forged_replayed_and_masquerading_frames(tmp_path: Path) -> None:
    port = free_udp_port()
    # the forgeries from 1.5 s to 3 s of the run, the replays from 3.5 s to 6.5 s
    forger = armed(tmp_path, port, shifted(tmp_path, "junk_and_forgery.yaml", 1.0))
    replayer = armed(tmp_path, port, shifted(tmp_path, "replay_and_masquerade.yaml", 3.0))
    ecu, plant = bench(tmp_path, port, "8")
    finish(forger[0], replayer[0], plant, ecu)
    forged, replayed = read(forger[1]), read(replayer[1])
    plant_sum, ecu_sum = read(tmp_path / "plant.json"), read(tmp_path / "ecu.json")
    assert plant_sum["plant_steps"] == 8_000  # both kept running through all of it
    sent = {s["index"]: s["sent"] for s in forged["steps"]}
    # UDP on a busy host drops datagrams, so counts are checked as "seen and rejected".
    assert sent[0] >= 100 and plant_sum["bus"]["receive_errors"]["junk"] >= 1
    assert ecu_sum["bus"]["receive_errors"]["junk"] >= 1
    command = plant_sum["bus"]["messages"]["ECU_Command"]
    assert sent[1] + sent[2] + sent[3] > 300 and command["crc"] >= 100  # CRC, data ID, bit
    steps = {s["action"]: s for s in replayed["steps"]}
    speeds = ecu_sum["bus"]["messages"]["PLANT_Speeds"]
    assert steps["delay"]["sent"] > 100 and speeds["wrong_sequence"] >= 1  # late replays
    assert steps["corrupt"]["sent"] > 50 and command["wrong_sequence"] >= 1  # counter jumps
    # The masquerade: each forged next frame passes E2E, so the real one is REPEATED; and a
    # late copy never moved the ECU's step count (it finished with the plant, step for step).
    # Whether a late copy got past E2E at all (then counted in stale_steps) is the host's
    # timing; the step clock's test rejects one deterministically.
    assert steps["freeze"]["sent"] > 100 and speeds["repeated"] >= 10
    assert ecu_sum["control_steps"] == 4000


@pytest.mark.slow
def test_inline_loss_puts_the_plant_in_its_safe_state_and_back(tmp_path: Path) -> None:
    port = free_udp_port()
    plan = str(ROOT / "faults" / "inline_loss.yaml")
    ecu, plant = bench(tmp_path, port, "5", "--faults", plan)
    finish(plant, ecu)
    plant_sum, ecu_sum = read(tmp_path / "plant.json"), read(tmp_path / "ecu.json")
    assert plant_sum["faults"]["dropped"] > 250  # about half of 500, then 25 in a row
    assert ecu_sum["faults"]["delayed"] > 0  # PLANT_Speeds held back 3 ms at the ECU
    safety = plant_sum["safety"]
    assert safety["safe_entries"] >= 1 and safety["resumed"] >= 1
    lateness_ms = plant_sum["timing"]["lateness_max_us"] / 1000
    assert all(6.0 <= lat <= 7.0 + lateness_ms for lat in safety["latencies_ms"])
    assert plant_sum["bus"]["messages"]["ECU_Command"]["frames_lost"] > 50
    assert plant_sum["plant_steps"] == 5000


def test_a_dbc_mismatch_refuses_to_actuate_on_both_nodes(tmp_path: Path) -> None:
    other = tmp_path / "other.dbc"
    shutil.copy(load_dbc().path, other)
    with other.open("a", encoding="utf-8") as text:
        text.write('\nCM_ BU_ ECU "edited: same layout, another file";\n')
    port = free_udp_port()
    ecu = child("ecu_node", *bus_flags(port), "--clock", "lockstep", "--duration", "1",
               "--dbc", str(other), "--summary", str(tmp_path / "ecu.json"))
    plant = child("plant_node", *bus_flags(port), "--clock", "lockstep", "--duration", "1",
                 "--summary", str(tmp_path / "plant.json"))
    finish(plant, ecu, statuses=(EXIT_SAFE_STATE,))  # both ran to the end, refusing: status 3
    plant_sum, ecu_sum = read(tmp_path / "plant.json"), read(tmp_path / "ecu.json")
    said = [line for line in plant.lines if "is not ours" in line]
    assert len(said) == 1 and said[0].endswith(": refusing to actuate")
    assert f"ECU_Heartbeat DbcHash {load_dbc(other).hash32:08x} is not ours" in said[0]
    assert any("is not ours" in line for line in ecu.lines)
    assert any("run ended in the safe state: exit status 3" in line for line in plant.lines)
    assert plant_sum["safety"]["dbc_identity"]["mismatch"] is True
    assert ecu_sum["safety"]["dbc_mismatch"] is True
    assert plant_sum["safety"]["state"] == "safe"
    assert abs(plant_sum["final"]["MotorSpeed"]) < 1.0  # nothing was actuated: it never moved

"""In-process speed per case (multiple of real time) and the ECU's compute time per step.

Each case runs `hevhil.harness.simulate.simulate` as shipped, behind a `RecordingLink`: the DBC
link itself, which also keeps what the ECU saw and what the plant got each control step
(two list appends per step, well under 1 % of a step). The recording is then replayed
into a fresh `Ecu`, timing every `step()` alone: the ECU is deterministic, so the replay
repeats the run's computations exactly (checked: the commands must come out identical).
The real-time loop benchmark replays the same recording into its paced loops.
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping
from pathlib import Path

from benchmarks.stats import summarise_ns
from hevhil.config import Config
from hevhil.harness.link import Link
from hevhil.harness.simulate import simulate
from hevhil.protocol.dbc import load_dbc
from hevhil.runtime.nodes import LoopTiming


class RecordingLink(Link):
    """The DBC link, keeping the dicts each side received, per control step."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.seen_by_ecu: list[dict] = []
        self.seen_by_plant: list[dict] = []

    def plant_to_ecu(self, measurements: Mapping[str, float], step: int) -> dict:
        seen = super().plant_to_ecu(measurements, step)
        self.seen_by_ecu.append(seen)
        return seen

    def ecu_to_plant(self, commands: Mapping[str, float], step: int) -> dict:
        got = super().ecu_to_plant(commands, step)
        self.seen_by_plant.append(got)
        return got


def run_case(config: Config, case: str, duration_s: float) -> tuple[dict, RecordingLink]:
    """One timed in-process run: wall time and the multiple of real time."""
    link = RecordingLink.from_default_dbc()
    started = time.perf_counter()
    result = simulate(config, case, link=link, duration_s=duration_s)
    wall = time.perf_counter() - started
    simulated = float(result.trace["t"][-1])
    return {"case": case, "simulated_s": simulated, "wall_s": wall,
            "x_realtime": simulated / wall,
            "friction_loss_kj": float(result.metrics["friction_loss_kj"])}, link


def ecu_step_times(config: Config, case: str, link: RecordingLink) -> dict:
    """p50/p99 of `Ecu.step` alone over the recorded run, and whether it replayed exactly."""
    from ecu_node.ecu import Ecu
    from ecu_node.protocol import EcuProtocol

    dbc = load_dbc()
    ecu = Ecu(config, EcuProtocol.from_dbc(dbc), case)
    timing, command_layout = LoopTiming.from_dbc(dbc), dbc.layout("ECU_Command")
    # The plant got the command after DBC quantisation: equal to within half a raw step.
    half_step = {s.name: s.scale / 2 for s in command_layout.signals}
    clock = time.perf_counter_ns
    samples, identical = [], True
    for k, seen in enumerate(link.seen_by_ecu):
        t_k = timing.step_time(k)  # exactly as the in-process run computes it
        before = clock()
        command = ecu.step(seen, t_k)
        samples.append(clock() - before)
        sent = link.seen_by_plant[k]
        identical = identical and all(abs(command[n] - sent[n]) <= half_step[n] for n in command)
    out = {"case": case, **summarise_ns(samples), "replay_matches_run": identical}
    out["kernel"] = kernel_step_times(config, case, link)
    return out


def kernel_step_times(config: Config, case: str, link: RecordingLink) -> dict[str, float]:
    """p50/p99 of the compiled control step alone (`ecu_node.control_step.control_step`, the
    call `Ecu.step` makes after turning the node's dict into numbers) over the same run."""
    from ecu_node import control_step as kernel
    from ecu_node.ecu import REQUIRED, Ecu
    from ecu_node.protocol import EcuProtocol

    dbc = load_dbc()
    ecu = Ecu(config, EcuProtocol.from_dbc(dbc), case)
    timing = LoopTiming.from_dbc(dbc)
    inputs = []
    for seen in link.seen_by_ecu:
        w_e, w_m, v, state, t_c = (float(seen[k]) for k in REQUIRED)
        inputs.append((1.0, w_e, w_m, v, state, t_c))
    clock, step = time.perf_counter_ns, kernel.control_step
    st, pr, table = ecu.st, ecu.params, ecu.cycle.table
    samples = []
    for k, meas in enumerate(inputs):
        t_k = timing.step_time(k)
        before = clock()
        step(st, pr, table, meas, t_k)
        samples.append(clock() - before)
    return summarise_ns(samples)


def save_recording(link: RecordingLink, path: Path) -> None:
    """What the loop benchmark replays: per control step, ECU inputs and plant inputs."""
    path.write_text(json.dumps({"seen_by_ecu": link.seen_by_ecu,
                                "seen_by_plant": link.seen_by_plant}), encoding="utf-8")


def run(config: Config, cases: tuple[str, ...], duration_s: float,
        recording: Path) -> dict:
    """The speed section: every case in process, the ECU step times, the recording saved."""
    rows, ecu_rows = [], []
    simulate(config, "III", duration_s=0.02)  # warm-up: first-call imports and caches
    for case in cases:
        row, link = run_case(config, case, duration_s)
        rows.append(row)
        ecu_rows.append(ecu_step_times(config, case, link))
        if case == "III":
            save_recording(link, recording)
    return {"in_process": rows, "ecu_step": ecu_rows}

"""What a soak is judged by, from `hevhil run`'s summary and the log read end to end (pure).

- `frames(result, log)`: per message, frames sent, received by the other node, taken away by
  the in-line fault plan, and what is left over once the start and the end are accounted for
  (frames the ECU sent before it heard the plant, which the plant may not have been listening
  to yet; frames sent after the other node's last step). The log is checked against both ends:
  the plant records what it sends and what reaches its socket, before its in-line faults.
  `explained`: what is missing beyond that is no more than the kernel dropped at a full
  receive buffer (a node that catches up after a stall sends its late steps back to back).
- `counters(result, log, n_control)`: the Step of PLANT_Speeds counts every control step in
  the log with no gap or repeat (8 bits, so it wrapped every 0.512 s); no alive counter
  (4 bits) went off but where the plan made it; the ECU's unwrapped step count ends where the
  plant's does; ECU_Command misses exactly the steps whose PLANT_Speeds did not reach the ECU
  (the plan dropped them, or the kernel) or reached it out of sequence (the first after a
  drop).
- `laps(result, samples)`: per lap both nodes' lateness, safe states and resident memory,
  beside the load average and the CPU time stolen by the hypervisor over that lap.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

PLANT_SENDS = ("PLANT_Torques", "PLANT_Speeds", "PLANT_Status", "PLANT_Heartbeat")
ECU_SENDS = ("ECU_Command", "ECU_Status", "ECU_Heartbeat")
COUNTER_TROUBLE = ("lost", "repeated", "wrong_sequence")
REJECTS = ("repeated", "wrong_sequence", "crc", "dlc", "range", "value_table")


def _dropped(faults: dict | None, message: str) -> int:
    return int(((faults or {}).get("by_message") or {}).get(message, {}).get("dropped", 0))


def frames(result: dict[str, Any], log: dict[str, Any]) -> list[dict[str, Any]]:
    """One row per message: the accounting the module docstring describes."""
    rows = []
    plant, ecu = result["plant_bus"], result["ecu_bus"]
    logged = log["by_message"]
    for message in (*PLANT_SENDS, *ECU_SENDS):
        by_plant = message in PLANT_SENDS
        sender, receiver = (plant, ecu) if by_plant else (ecu, plant)
        faults = result["ecu_faults"] if by_plant else result["plant_faults"]
        sent = int(sender["sent"].get(message, 0))
        heard = int(receiver["messages"][message]["received"])
        if not by_plant:
            heard += int(plant.get("received_before_start", {}).get(message, 0))
        dropped = _dropped(faults, message)
        missing = sent - heard - dropped
        before = 0 if by_plant else int(ecu["sent_before_peer"].get(message, 0))
        after = 1 if by_plant else sent - int(ecu["sent_before_last_step"].get(message, sent))
        in_log = int(logged.get(message, {}).get("frames", 0))
        log_expected = sent if by_plant else heard + dropped
        rows.append({"message": message, "from": "PLANT" if by_plant else "ECU", "sent": sent,
                     "received": heard, "dropped_by_plan": dropped, "missing": missing,
                     "start_and_end_bound": before + after, "in_log": in_log,
                     "log_matches": in_log == log_expected,
                     "explained": 0 <= missing <= before + after})
    return rows


def explained(rows: list[dict[str, Any]], kernel_drops: int) -> bool:
    """Nothing missing that neither the start and end nor the kernel's drops account for."""
    beyond = sum(max(0, r["missing"] - r["start_and_end_bound"]) for r in rows)
    return all(r["missing"] >= 0 for r in rows) and beyond <= kernel_drops


def counters(result: dict[str, Any], log: dict[str, Any], n_control: int) -> dict[str, Any]:
    """The step and alive counters over the whole run (the module docstring's checks)."""
    speeds, commands = log["PLANT_Speeds_step"], log["ECU_Command_step"]
    by = log["by_message"]
    plant_counters = {m: {k: by.get(m, {}).get(k, 0) for k in COUNTER_TROUBLE}
                      for m in PLANT_SENDS}
    ecu_counters = {m: {k: by.get(m, {}).get(k, 0) for k in COUNTER_TROUBLE} for m in ECU_SENDS}
    unanswered = _dropped(result["ecu_faults"], "PLANT_Speeds")
    at_ecu = result["ecu_bus"]["messages"]["PLANT_Speeds"]
    heard = int(at_ecu["received"])
    lost = int(result["plant_bus"]["sent"].get("PLANT_Speeds", 0)) - heard - unanswered
    # a frame that follows a drop carries a counter out of sequence: judged, not answered
    rejected = sum(int(at_ecu.get(kind, 0)) for kind in REJECTS)
    stale = int((result.get("ecu_safety") or {}).get("stale_steps", 0))
    ecu_steps = result.get("ecu_control_steps")
    return {
        "plant_steps_in_log": speeds["steps"], "control_steps": n_control,
        "step_gaps": speeds["gaps"], "step_repeats": speeds["repeats"],
        "steps_exact": speeds["steps"] == n_control and not speeds["gaps"]
        and not speeds["repeats"],
        "plant_alive_counters": plant_counters,
        "plant_counters_clean": not any(v for c in plant_counters.values() for v in c.values()),
        "ecu_alive_counters": ecu_counters,
        "ecu_counters_clean": not any(v for c in ecu_counters.values() for v in c.values()),
        "ecu_control_steps": ecu_steps, "ecu_steps_match": ecu_steps == n_control,
        "commands_missing": commands["missing"], "speeds_dropped_at_ecu": unanswered,
        "speeds_lost_before_the_ecu": lost, "speeds_rejected_at_ecu": rejected,
        "stale_steps": stale,
        "commands_explained": commands["missing"] == unanswered + lost + rejected,
    }


def _window(samples: Sequence[tuple[float, float, float]], start: float,
            end: float) -> tuple[float | None, float | None]:
    """Mean load average and steal share of the samples taken in (start, end]."""
    inside = [(load, steal) for t, load, steal in samples if start < t <= end]
    if not inside:
        return None, None
    return (sum(x for x, _ in inside) / len(inside), sum(y for _, y in inside) / len(inside))


def laps(result: dict[str, Any], samples: Sequence[tuple[float, float, float]],
         started: float) -> list[dict[str, Any]]:
    """One row per lap: both nodes' figures of that lap beside the machine's."""
    plant = (result.get("plant_laps") or {}).get("laps") or []
    ecu = {lap["lap"]: lap for lap in (result.get("ecu_laps") or {}).get("laps") or []}
    rows, previous = [], started
    for lap in plant:
        load, steal = _window(samples, previous, lap["wall_end_s"])
        previous = lap["wall_end_s"]
        other = ecu.get(lap["lap"], {})
        rows.append({"lap": lap["lap"], "plant": lap.get("lateness"),
                     "ecu": other.get("lateness"), "plant_safe": lap.get("safe_entries"),
                     "ecu_safe": other.get("safe_entries"), "plant_rss_kib": lap.get("rss_kib"),
                     "ecu_rss_kib": other.get("rss_kib"), "load": load, "steal": steal,
                     "modes": [name for _t, name, _v in lap["modes"]],
                     "back_to_ev_kmh": back_to_ev(lap["modes"])})
    return rows


def back_to_ev(modes: Sequence[Sequence[Any]]) -> float | None:
    """The speed at which the lap went back to EV after its last HYBRID (None: it did not)."""
    names = [name for _t, name, _v in modes]
    if "HYBRID" not in names:
        return None
    last = len(names) - 1 - names[::-1].index("HYBRID")
    return next((v for _t, name, v in modes[last:] if name == "EV"), None)

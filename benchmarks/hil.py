"""Sections 2, 3 (lockstep), 5 (measured) and 6: the two nodes as processes on udp_multicast.

- realtime: `python -m ecu_node` and the probed plant (benchmarks.plant_probe, which is
  plant_node's own loop) on a private port: sensor-to-actuator latency, the plant's loop
  lateness over a real bus, the frames and exact bits that crossed, each node's peak RSS;
- lockstep: `python -m ecu_node` and `python -m plant_node` as shipped: simulated seconds
  per wall second of the plant's loop (start-up excluded, and separately included), RSS.
Each pair gets a port of its own (Linux delivers multicast by port, not by group).
"""

from __future__ import annotations

import json
from pathlib import Path

from benchmarks.procs import finish_all, module_argv, start
from hevhil.canio.bus import MULTICAST_GROUP, free_udp_port


def bus_flags(port: int) -> list[str]:
    return ["-i", "udp_multicast", "-c", MULTICAST_GROUP, "--bus-kwargs", f"port={port}"]


def _pair(plant_module: str, clock: str, seconds: float, workdir: Path,
          extra_plant: list[str]) -> dict:
    flags = [*bus_flags(free_udp_port()), "--clock", clock, "--case", "III",
             "--duration", str(seconds)]
    summaries = {n: workdir / f"{clock}-{n}.json" for n in ("ecu", "plant")}
    ecu = start(module_argv("ecu_node", *flags, "--summary", str(summaries["ecu"])),
                workdir / f"{clock}-ecu.log")
    plant = start(module_argv(plant_module, *flags, "--summary", str(summaries["plant"]),
                              *extra_plant), workdir / f"{clock}-plant.log")
    done_plant, done_ecu = finish_all([plant, ecu], 120 + 20 * seconds)
    out: dict = {"clock": clock, "plant_exit": done_plant.returncode,
                 "ecu_exit": done_ecu.returncode, "wall_with_startup_s": done_plant.wall_s,
                 "peak_rss_mib": {"plant": done_plant.peak_rss_mib, "ecu": done_ecu.peak_rss_mib}}
    if done_plant.returncode or done_ecu.returncode:
        out["error"] = (done_plant.output + done_ecu.output).strip().splitlines()[-3:]
        return out
    out["summaries"] = {n: json.loads(p.read_text(encoding="utf-8")) for n, p in summaries.items()}
    return out


def realtime(seconds: float, workdir: Path) -> dict:
    probe_file = workdir / "realtime-probe.json"
    out = _pair("benchmarks.plant_probe", "realtime", seconds, workdir,
                ["--probe-out", str(probe_file)])
    if "error" not in out:
        out["probe"] = json.loads(probe_file.read_text(encoding="utf-8"))
        out["ecu_response"] = {k: v for k, v in out["summaries"]["ecu"]["timing"].items()}
    out.pop("summaries", None)
    return out


def lockstep(seconds: float, workdir: Path) -> dict:
    out = _pair("plant_node", "lockstep", seconds, workdir, [])
    if "error" not in out:
        plant = out.pop("summaries")["plant"]
        out["simulated_s"] = plant["simulated_s"]
        out["loop_wall_s"] = plant["wall_s"]
        out["x_realtime"] = plant["simulated_s"] / plant["wall_s"]
        out["x_realtime_with_startup"] = plant["simulated_s"] / out["wall_with_startup_s"]
        out["friction_loss_kj"] = plant.get("metrics", {}).get("friction_loss_kj")
    return out

"""The dashboard's run control without a browser: it starts `hevhil run` as children of its own
(the shared supervisor), with the dashboard's UDS secret, relays their lines, and a stop ends
the run."""

from __future__ import annotations

from pathlib import Path

from hevhil.canio.bus import free_udp_port
from hevhil.protocol.dbc import load_dbc
from hevhil.tools.dashboard.control import RunControl

WAIT_S = 60.0


def test_a_run_started_from_the_page_relays_its_lines_and_stops(tmp_path: Path) -> None:
    flags = ["-i", "udp_multicast", "--bus-kwargs", f"port={free_udp_port()}"]
    secret = tmp_path / "uds-secret"
    secret.write_text("the dashboard's secret\n")
    control = RunControl(flags, {}, Path(load_dbc().path), secret)
    control.start("III", "lockstep", 600.0, None)
    (run,) = control.procs
    run.wait_for("plant: t=1 s", WAIT_S)  # both nodes up and stepping
    # its ECU holds the dashboard's secret, so the calibration panel can unlock it
    assert run.wait_for("UDS security: secret from", WAIT_S).endswith(str(secret))
    assert control.running() and control.status()["running"]
    control.stop()
    status = control.status()
    assert not status["running"] and status["exit"][0] is not None
    assert any(line.startswith("plant: bus udp_multicast") for line in status["output"])

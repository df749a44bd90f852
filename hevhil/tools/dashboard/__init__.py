"""`hevhil dashboard [bus flags] [--host H] [--port P] [--dbc FILE] [--control]
[--uds-secret-file FILE]`: the bench's ControlDesk in a browser: live plots, per-message health
and every signal, from the bus; with --control, runs and calibration.

A listen-only process of its own (it sends no frame but the calibration panel's UDS requests,
when a user asks for one), so it cannot slow the nodes but by the CPU it takes, which the
benchmarks measure. Safe by default: bound to 127.0.0.1, and read-only; another host only when
asked (with a warning), runs and calibration writes only with --control and the token it
prints (the writes also need the ECU's SecurityAccess secret, --uds-secret-file). This
module only parses and checks: the web parts (Starlette, uvicorn) are the `dashboard` extra and
are imported once they are known to be installed.
"""

from __future__ import annotations

import argparse
import importlib.util
import ipaddress
import sys
import threading
import time
from pathlib import Path

import can

from hevhil.canio import bus as hbus
from hevhil.canio import live_runs
from hevhil.config import load_config
from hevhil.errors import ConfigError, HevhilError
from hevhil.protocol.dbc import load_dbc
from hevhil.protocol.uds.security import add_secret_argument, resolve_secret

EXTRA_MODULES = ("starlette", "uvicorn", "websockets")
DEFAULT_PORT = 8050
FAULTS_FOLDER = Path(__file__).resolve().parents[3] / "faults"


def add_dashboard_arguments(parser: argparse.ArgumentParser) -> None:
    hbus.add_bus_arguments(parser)
    parser.add_argument("--host", default="127.0.0.1",
                        help="address to serve on (default: %(default)s, this machine only)")
    parser.add_argument("--port", type=int, default=DEFAULT_PORT,
                        help="TCP port of the page (default: %(default)s; 0: any free one)")
    parser.add_argument("--dbc", type=Path, metavar="FILE", help="DBC (default: the shipped one)")
    parser.add_argument("--config", type=Path, metavar="DIR",
                        help="the runs' config folder: its drive cycle is drawn as the target "
                             "speed, which the bus does not carry (default: the shipped one)")
    parser.add_argument("--control", action="store_true",
                        help="also start and stop runs from the page (asks for the token "
                             "printed at start)")
    parser.add_argument("--faults", type=Path, metavar="DIR",
                        help=f"--control: folder of fault plans offered (default: {FAULTS_FOLDER}"
                             ", where there is one)")
    add_secret_argument(parser)  # --control: the calibration panel's SecurityAccess, as diag's


def missing_extra() -> str | None:
    """The one line naming the extra to install, or None when everything is there."""
    missing = [m for m in EXTRA_MODULES if importlib.util.find_spec(m) is None]
    if not missing:
        return None
    return (f"hevhil dashboard needs {', '.join(missing)}: "
            "pip install 'hevhil[dashboard]'")


def check_host(host: str) -> bool:
    """True for a loopback address; ConfigError for what is no address at all."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        raise ConfigError(f"--host: expected an IP address such as 127.0.0.1, got {host!r}"
                          ) from None


def run_dashboard(args: argparse.Namespace) -> int:
    problem = missing_extra()
    if problem is not None:
        raise HevhilError(problem)
    if not 0 <= args.port <= 65535:
        raise ConfigError(f"--port: expected 0..65535, got {args.port}")
    loopback = check_host(args.host)
    if args.faults is not None and not args.faults.is_dir():
        raise ConfigError(f"--faults: {args.faults}: no such folder")
    if args.control:
        resolve_secret(args.uds_secret_file)  # an unreadable file: one line, before serving
    dbc = load_dbc(args.dbc)
    config = load_config(args.config)
    from hevhil.tools.dashboard import server  # the extra is installed: now import it
    from hevhil.tools.dashboard.calibration import CalibrationPanel
    from hevhil.tools.dashboard.control import RunControl, bus_flags, bus_plans, new_token
    from hevhil.tools.dashboard.live import LiveState

    try:
        sock = server.listen_socket(args.host, args.port)
    except OSError as exc:
        raise HevhilError(f"cannot serve on {args.host}:{args.port}: "
                          f"{exc.strerror or exc} (another dashboard? try --port)") from None
    live_runs.follow_announced(args, "dashboard")
    bus, description = hbus.open_bus(args, [m.frame_id for m in dbc.db.messages])  # deep buffer
    flags = bus_flags(args)
    hint = "hevhil run " + " ".join(flags)
    state = LiveState(dbc, time.time_ns(), description, hint, config.scenario.drive_cycle)
    lock = threading.Lock()
    dash = server.Dashboard(state, lock)
    if args.control:
        dash.control = RunControl(flags, bus_plans(args.faults or FAULTS_FOLDER, dbc), dbc.path,
                                  args.uds_secret_file)
        dash.calibration = CalibrationPanel(args, dbc)
        dash.token = new_token()
    # the page and the console say why the bus is silent (live.silence_reason), with the run
    # announced on another bus, if one is
    state.elsewhere = live_runs.Silence("dashboard", args, description).elsewhere
    notifier = can.Notifier(bus, [server.Listener(state, lock)], timeout=0.1)
    port = sock.getsockname()[1]
    shown_host = f"[{args.host}]" if ":" in args.host else args.host
    url = f"http://{shown_host if loopback or args.host != '0.0.0.0' else '127.0.0.1'}:{port}/"
    if not loopback:
        print(f"hevhil dashboard: warning: serving on {args.host}:{port}, reachable from other "
              "machines on that network", file=sys.stderr, flush=True)
    print(f"hevhil dashboard: listening on {description}", file=sys.stderr, flush=True)
    if dash.calibration is not None:  # before the URL, which a user (or a test) waits for
        print(f"hevhil dashboard: calibration panel: {dash.calibration.secret.describe()}",
              file=sys.stderr, flush=True)
    if dash.control is not None:
        print(f"hevhil dashboard: serving {url}?token={dash.token} (--control: runs start and "
              "stop from the page; requests without this token are refused)",
              file=sys.stderr, flush=True)
    else:
        print(f"hevhil dashboard: serving {url} (read-only)", file=sys.stderr, flush=True)
    try:
        server.serve(server.build_app(dash, description), sock)
    finally:
        if dash.control is not None:
            dash.control.stop()
        notifier.stop()
        bus.shutdown()
        sock.close()
    return 0

"""The dashboard process: a bus listener thread and a small Starlette app under uvicorn.

- A python-can Notifier thread judges every frame into the `LiveState` (under one lock).
- `/` is the page and `/static/` its script, style and the vendored uPlot (no CDN).
- `/ws` pushes, UPDATE_HZ times a second, the view and the plotted rows this client has not
  seen yet; each client has its own loop, so a slow browser slows only itself.
- `/api/view` is the same view as JSON (for scripts and curl).
- With `--control`, `/api/control` (status), `/api/run` and `/api/stop` (POST) need the token,
  as do `/api/calibration` (the ECU's calibratable parameters, read over UDS) and
  `/api/calibrate` (POST {"name", "value"}: written over UDS, then read back).

Starlette + websockets + uPlot was chosen over a Bokeh server by measurement (README,
"Dashboard in the browser"): it kept up with 20 updates a second where Bokeh fell behind, for
less CPU, with a page a fiftieth of the weight.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
import signal
import socket
import sys
import threading
import time
from collections import Counter
from collections.abc import AsyncIterator
from dataclasses import dataclass
from pathlib import Path

import can
import uvicorn
from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse, Response
from starlette.routing import Mount, Route, WebSocketRoute
from starlette.staticfiles import StaticFiles
from starlette.websockets import WebSocket, WebSocketDisconnect

from hevhil.canio.inbox import count_error
from hevhil.errors import HevhilError
from hevhil.tools.dashboard.calibration import CalibrationPanel
from hevhil.tools.dashboard.control import RunControl, token_status
from hevhil.tools.dashboard.live import LiveState
from hevhil.tools.dashboard.timeline import COLUMNS, HISTORY_S

UPDATE_HZ = 20
SILENCE_CHECK_S = 0.5
STATIC = Path(__file__).with_name("static")


class Listener(can.Listener):
    """The Notifier's listener: judges each frame into the state, nothing else."""

    def __init__(self, state: LiveState, lock: threading.Lock) -> None:
        self.state, self.lock = state, lock
        self.errors: Counter = Counter()

    def on_message_received(self, msg: can.Message) -> None:
        fallback = time.time_ns()
        with self.lock:
            self.state.ingest(msg, fallback)

    def on_error(self, exc: Exception) -> None:
        with self.lock:
            count_error(self.errors, exc)
            self.state.bus_errors = sum(self.errors.values())


@dataclass
class Dashboard:
    """What the app's routes share."""

    state: LiveState
    lock: threading.Lock
    control: RunControl | None = None
    calibration: CalibrationPanel | None = None  # with --control
    token: str = ""

    def page_config(self) -> dict:
        dbc = self.state.dbc
        bands = {signal: {int(k): str(v) for k, v in
                          (dbc.message(message).get_signal_by_name(signal).choices or {}).items()}
                 for message, signal in (("ECU_Command", "DriveMode"),
                                         ("PLANT_Speeds", "ClutchState"))}
        return {"columns": COLUMNS, "history_s": HISTORY_S, "update_hz": UPDATE_HZ,
                "control": self.control is not None, "bands": bands,
                "drive_cycle": self.state.timeline.drive_cycle is not None}

    def refused(self, request: Request) -> Response | None:
        if self.control is None:
            return JSONResponse({"error": "read-only: start with --control"}, 404)
        status = token_status(self.token, request.headers.get("authorization"),
                              request.query_params.get("token"))
        if status == 200:
            return None
        return JSONResponse({"error": "token required" if status == 401 else "wrong token"},
                            status)


def calibration_value(given: object) -> float:
    """The number a calibration request carries (the page sends the field's text)."""
    try:
        value = float(given)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"value: expected a number, got {given!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"value: expected a finite number, got {given!r}")
    return value


def build_app(dash: Dashboard, bus_line: str) -> Starlette:
    async def page(_: Request) -> Response:
        return FileResponse(STATIC / "index.html", headers={"Cache-Control": "no-store"})

    async def view(_: Request) -> Response:
        with dash.lock:
            return JSONResponse(dash.state.view(time.time_ns()))

    async def control_status(request: Request) -> Response:
        if (refused := dash.refused(request)) is not None:
            return refused
        assert dash.control is not None
        return JSONResponse(dash.control.status())

    async def start_run(request: Request) -> Response:
        if (refused := dash.refused(request)) is not None:
            return refused
        assert dash.control is not None
        try:
            body = await request.json()
            duration = body.get("duration")
            dash.control.start(str(body.get("case", "III")), str(body.get("clock", "lockstep")),
                               None if duration in (None, "") else float(duration),
                               body.get("plan") or None)
        except (ValueError, TypeError, AttributeError) as exc:
            return JSONResponse({"error": str(exc)}, 400)
        return JSONResponse(dash.control.status())

    async def stop_run(request: Request) -> Response:
        if (refused := dash.refused(request)) is not None:
            return refused
        assert dash.control is not None
        await asyncio.to_thread(dash.control.stop)
        return JSONResponse(dash.control.status())

    async def read_calibration(request: Request) -> Response:
        if (refused := dash.refused(request)) is not None:
            return refused
        assert dash.calibration is not None
        return JSONResponse(await asyncio.to_thread(dash.calibration.read))

    async def write_calibration(request: Request) -> Response:
        if (refused := dash.refused(request)) is not None:
            return refused
        assert dash.calibration is not None
        try:
            body = await request.json()
            name, value = str(body.get("name", "")), calibration_value(body.get("value"))
            answer = await asyncio.to_thread(dash.calibration.write, name, value)
        except (ValueError, AttributeError, HevhilError) as exc:
            return JSONResponse({"error": f"calibrate: {exc}"}, 400)
        # the ECU refused or did not answer: the dashboard's upstream failed
        return JSONResponse(answer, 502 if answer["error"] else 200)

    async def stream(ws: WebSocket) -> None:
        await ws.accept()
        await ws.send_text(json.dumps({"config": dash.page_config()}))
        run, seq, period = -1, 0, 1.0 / UPDATE_HZ
        due = time.monotonic()
        try:
            while True:
                with dash.lock:
                    update = dash.state.view(time.time_ns())
                    timeline = dash.state.timeline
                    rows, clear = timeline.rows_since(run, seq)
                    run, seq = timeline.run, timeline.seq
                update.update(rows=rows, clear=clear, sent_s=time.time())
                await ws.send_text(json.dumps(update, separators=(",", ":")))
                due += period
                await asyncio.sleep(max(0.0, due - time.monotonic()))
        except (WebSocketDisconnect, RuntimeError):
            return  # the page went away

    async def watch_silence() -> None:
        said = False
        while True:
            await asyncio.sleep(SILENCE_CHECK_S)
            with dash.lock:
                reason = dash.state.view(time.time_ns())["silent"]
            if reason and not said:
                print(f"hevhil dashboard: {reason}", file=sys.stderr, flush=True)
            elif not reason and said:
                print(f"hevhil dashboard: frames on {bus_line}", file=sys.stderr, flush=True)
            said = bool(reason)

    @contextlib.asynccontextmanager
    async def lifespan(_: Starlette) -> AsyncIterator[None]:
        task = asyncio.create_task(watch_silence())
        yield
        task.cancel()

    async def no_icon(_: Request) -> Response:
        return Response(status_code=204)

    routes = [Route("/", page), Route("/favicon.ico", no_icon), Route("/api/view", view),
              Route("/api/control", control_status), Route("/api/run", start_run,
                                                           methods=["POST"]),
              Route("/api/stop", stop_run, methods=["POST"]),
              Route("/api/calibration", read_calibration),
              Route("/api/calibrate", write_calibration, methods=["POST"]),
              WebSocketRoute("/ws", stream), Mount("/static", StaticFiles(directory=STATIC))]
    return Starlette(routes=routes, lifespan=lifespan)


def listen_socket(host: str, port: int) -> socket.socket:
    """A bound, listening TCP socket (OSError if the address is taken or not ours)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
        sock.listen(128)
    except OSError:
        sock.close()
        raise
    return sock


class Stopped(Exception):
    """SIGTERM: uvicorn shuts down, then re-raises the signal, which lands here."""


def _stopped(signum: int, _frame: object) -> None:
    raise Stopped(signal.Signals(signum).name)


def serve(app: Starlette, sock: socket.socket) -> None:
    """Run uvicorn on `sock` until Ctrl-C or SIGTERM (both return, so the caller cleans up)."""
    previous = signal.signal(signal.SIGTERM, _stopped)
    config = uvicorn.Config(app, log_level="warning", access_log=False, lifespan="on",
                            ws_per_message_deflate=False, timeout_graceful_shutdown=1)
    try:
        uvicorn.Server(config).run(sockets=[sock])
    except (Stopped, KeyboardInterrupt):
        pass
    finally:
        signal.signal(signal.SIGTERM, previous)

"""The Bokeh-server alternative to `hevhil dashboard`, kept only to measure the library choice
(benchmarks.dashboard_choice); not part of hevhil.

    python -m benchmarks.bokeh_dashboard --port P <bus flags>

The same frames are judged into the same `LiveState` on a Notifier thread; a periodic callback
(20 Hz) streams the same decimated rows into one ColumnDataSource drawn by five figures (the
same series as the page's plots) and puts the message table and every signal's value into a
Div, as the page shows them. `window.dashboard.updates` / `.latency` are kept by a CustomJS
callback the same way the page does, so both are measured alike.
"""

from __future__ import annotations

import argparse
import logging
import sys
import threading
import time

import can
from bokeh.layouts import column
from bokeh.models import ColumnDataSource, CustomJS, DataRange1d, Div
from bokeh.plotting import figure
from bokeh.server.server import Server

from hevhil.canio.bus import add_bus_arguments, open_bus
from hevhil.protocol.dbc import load_dbc
from hevhil.tools.dashboard.live import LiveState
from hevhil.tools.dashboard.server import UPDATE_HZ, Listener
from hevhil.tools.dashboard.timeline import COLUMNS, HISTORY_S, ROW_STEPS

PLOTS = (("EngineSpeed", "MotorSpeed", "EngineSpeedTarget"),
         ("EngineTorqueReq", "MotorTorqueReq", "ClutchTorque", "ClutchForceReq"),
         ("VehicleSpeed", "TargetSpeed"), ("Jerk",), ("DriveMode", "ClutchState"))
COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#ff7f0e")
MEASURE = """
window.dashboard = window.dashboard || {updates: 0, latency: []};
window.dashboard.updates++;
const newest = cb_obj.data.newest[0];
requestAnimationFrame(() => requestAnimationFrame(() =>
    window.dashboard.latency.push(Date.now() / 1000 - newest)));
"""


def make_app(state: LiveState, lock: threading.Lock):
    rollover = round(HISTORY_S / (ROW_STEPS * load_dbc().control_period_ns / 1e9))

    def app(doc) -> None:
        rows = ColumnDataSource({c: [] for c in COLUMNS})
        tick = ColumnDataSource({"newest": [0.0], "sent": [0.0]})
        tick.js_on_change("data", CustomJS(code=MEASURE))
        x_range = DataRange1d(follow="end", follow_interval=20, range_padding=0)
        figures = []
        for series in PLOTS:
            fig = figure(height=150, width=780, x_range=x_range, output_backend="canvas")
            for name, color in zip(series, COLORS, strict=False):
                fig.line("t", name, source=rows, color=color, legend_label=name)
            figures.append(fig)
        tables = Div(text="")
        doc.add_root(column(*figures, tables))
        doc.add_root(tick)  # a model no root refers to is not sent to the page
        cursor = {"run": -1, "seq": 0}

        def update() -> None:
            with lock:
                view = state.view(time.time_ns())
                new, clear = state.timeline.rows_since(cursor["run"], cursor["seq"])
                cursor.update(run=state.timeline.run, seq=state.timeline.seq)
            data = {c: [row[i] for row in new] for i, c in enumerate(COLUMNS)}
            if clear:
                rows.data = data
            elif new:
                rows.stream(data, rollover=rollover)
            tables.text = _html(view)
            tick.data = {"newest": [view["newest_frame_s"]], "sent": [time.time()]}

        doc.add_periodic_callback(update, 1000 // UPDATE_HZ)

    return app


def _html(view: dict) -> str:
    messages = "".join(f"<tr><td>{m['name']}</td><td>{m['rate_hz']}</td><td>{m['age_ms']}</td>"
                       f"<td>{m['status']}</td><td>{m['errors']}</td></tr>"
                       for m in view["messages"])
    signals = "".join(f"<tr><td>{k}</td><td data-signal='{k}'>{v}</td></tr>"
                      for k, v in view["signals"].items())
    return f"<table>{messages}</table><table>{signals}</table>"


def main() -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bokeh_dashboard")
    add_bus_arguments(parser)
    parser.add_argument("--port", type=int, required=True)
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING)  # the server's callback errors, on stderr
    dbc = load_dbc()
    bus, description = open_bus(args, [m.frame_id for m in dbc.db.messages])
    state, lock = LiveState(dbc, time.time_ns(), description, "-"), threading.Lock()
    notifier = can.Notifier(bus, [Listener(state, lock)], timeout=0.1)
    server = Server({"/": make_app(state, lock)}, port=args.port, address="127.0.0.1",
                    allow_websocket_origin=[f"127.0.0.1:{args.port}"])
    server.start()
    print(f"bokeh dashboard: serving http://127.0.0.1:{args.port}/", file=sys.stderr,
          flush=True)
    try:
        server.io_loop.start()
    finally:
        notifier.stop()
        bus.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())

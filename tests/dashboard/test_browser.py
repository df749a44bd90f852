"""The dashboard in a real browser (Debian's Chromium driven by Playwright) while real lockstep
runs play on a bus port of the test's own: the page loads and says why it is silent, its plots
and `data-signal` values follow the frames the test itself receives, a case III run shows the
engine pulling up to the driven plate as it happens (and the driven plate's speed through the
slip as the bus carried it), --control works from the page with the token and refuses
without it, and its calibration panel writes a value to a running ECU and shows it read back.

Set HEVHIL_DASHBOARD_SCREENSHOT=FILE to keep the case III screenshot (docs/figures has one).
"""

from __future__ import annotations

import os
import shutil
import sys
import threading
from pathlib import Path

import cantools
import pytest

from benchmarks import browser
from hevhil.canio.bus import deepen_receive_buffer, free_udp_port
from hevhil.config import load_config
from hevhil.protocol.dbc import load_dbc

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "watch"))
from live_procs import calibratable_run, dashboard, lockstep_run, secret_file  # noqa: E402
from traffic import default_bus  # noqa: E402

pytestmark = [pytest.mark.browser,
              pytest.mark.skipif(browser.missing() is not None, reason=str(browser.missing()))]
WAIT_MS = 60_000  # bound of every wait for the page (a loaded 2-core host is slow to start runs)
SPEED = "PLANT_Speeds.VehicleSpeed"
CASE_III_S = 20  # the slip is at 13.4-14.0 s: the run goes on for 6 s after the lock


@pytest.fixture(scope="module")
def chromium():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        launched = browser.launch(playwright)
        yield launched
        launched.close()


@pytest.fixture()
def page(chromium):
    context = chromium.new_context(viewport={"width": 1400, "height": 1000})
    opened = context.new_page()
    errors: list[str] = []
    opened.on("pageerror", lambda exc: errors.append(str(exc)))
    yield opened
    context.close()
    assert errors == [], f"the page raised: {errors}"


class Frames:
    """What the test itself receives of PLANT_Speeds on the bus, decoded by cantools."""

    def __init__(self, port: int) -> None:
        self.db = cantools.database.load_file(str(load_dbc().path))
        self.speeds: list[float] = []
        self.motor: list[float] = []
        self._bus = default_bus(port)
        deepen_receive_buffer(self._bus)  # as the dashboard's: the test must not lose frames
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        frame_id = self.db.get_message_by_name("PLANT_Speeds").frame_id
        while not self._done.is_set():
            msg = self._bus.recv(0.1)
            if msg is not None and msg.arbitration_id == frame_id:
                values = self.db.decode_message(frame_id, msg.data)
                self.speeds.append(values["VehicleSpeed"])
                self.motor.append(values["MotorSpeed"])

    def close(self) -> None:
        self._done.set()
        self._thread.join(10)
        self._bus.shutdown()


RECORD_SHOWN = """key => {  // every text the page shows for one signal, in order
    window.shown = [];
    new MutationObserver(() => window.shown.push(window.dashboard.cells[key].textContent))
        .observe(window.dashboard.cells[key], {childList: true, characterData: true,
                                               subtree: true});
}"""

SLIP_SEEN = """() => {  // a LOCKED row after SLIPPING rows: the engagement is on the page
    const s = window.dashboard.data.ClutchState || [];
    const slip = s.indexOf(1);
    return slip >= 0 && s.indexOf(2, slip) > slip;
}"""


def test_the_silent_page_says_what_it_listens_on(page) -> None:
    port = free_udp_port()
    with dashboard(port) as (url, _):
        page.goto(url)
        banner = page.locator("#silent")
        banner.wait_for(state="visible", timeout=WAIT_MS)
        assert f"port={port}" in banner.inner_text() and "No run?" in banner.inner_text()
        assert page.inner_text(f"[data-signal='{SPEED}']") == "-"


def test_a_case_iii_run_is_seen_live_and_matches_the_bus(page, tmp_path) -> None:
    port = free_udp_port()
    frames = Frames(port)
    try:
        with dashboard(port) as (url, _):
            page.goto(url)
            page.wait_for_function("window.dashboard.updates > 0", timeout=WAIT_MS)
            page.evaluate(RECORD_SHOWN, SPEED)
            with lockstep_run(port, "III", CASE_III_S) as run:
                page.wait_for_function("(window.dashboard.data.t || []).length > 100",
                                       timeout=WAIT_MS)
                updates = page.evaluate("window.dashboard.updates")
                page.wait_for_function(SLIP_SEEN, timeout=WAIT_MS, polling="raf")
                data = page.evaluate("window.dashboard.data")
                # as it happens: the page had the lock-up before the run's end reached it
                assert data["t"][-1] < CASE_III_S - 1
                page.select_option("#window", "10")  # the last 10 s: the slip in the middle
                shot = tmp_path / "dashboard.png"
                page.screenshot(path=str(shot), full_page=True)
                assert page.evaluate("window.dashboard.updates") > updates  # plots moved on
                assert run.wait(300) == 0
            page.wait_for_function(  # and the rest of the run came after it, live
                f"window.dashboard.data.t.at(-1) > {data['t'][-1] + 1}", timeout=WAIT_MS)
            assert_engagement(data)
            last = frames.speeds[-1]
            page.wait_for_function(  # after the run, the page settles on the last frame
                "([key, v]) => Math.abs(+window.dashboard.cells[key].textContent - v) <= 0.05",
                arg=[SPEED, last], timeout=WAIT_MS)
            shown = page.evaluate("window.shown")
    finally:
        frames.close()
    assert_tracks(shown, frames.speeds, step=0.05)
    slip = slice(data["ClutchState"].index(1), None)  # the driven plate through the slip
    assert_tracks([str(v) for v in data["MotorSpeed"][slip]], frames.motor, step=0.25)
    assert shot.stat().st_size > 10_000
    if os.environ.get("HEVHIL_DASHBOARD_SCREENSHOT"):
        shutil.copy(shot, os.environ["HEVHIL_DASHBOARD_SCREENSHOT"])


def assert_engagement(data: dict) -> None:
    """The engine pulling up to the driven plate, from the page's own plotted rows (how far the
    driven plate dips is the controller's business: `assert_tracks` checks the page shows its
    speed through the slip as the bus carried it)."""
    state = data["ClutchState"]
    first_slip = state.index(1)
    locked = state.index(2, first_slip)
    engine, motor = data["EngineSpeed"], data["MotorSpeed"]
    slip = range(first_slip, locked)
    assert len(slip) >= 5, "the slip spans several plotted rows"
    assert engine[first_slip] < motor[first_slip] - 200  # the engine starts well below
    slip_speed = [motor[i] - engine[i] for i in slip]
    assert all(b < a for a, b in zip(slip_speed, slip_speed[1:], strict=False)), \
        "the engine closes on the driven plate row after row"
    assert abs(engine[locked] - motor[locked]) <= 1.0  # and meets it at the lock


def assert_tracks(shown: list[str], bus: list[float], step: float) -> None:
    """Every value the page showed is one the bus carried (within one DBC step), and it
    changed with the frames rather than once."""
    values = [float(text) for text in shown if text not in ("", "-")]
    assert len(set(values)) >= 10, f"the page showed too few values: {shown[:20]}"
    carried = sorted(set(bus))
    for value in values:
        nearest = min(carried, key=lambda v: abs(v - value))
        assert abs(nearest - value) <= step + 1e-9, f"page {value}, nearest on the bus {nearest}"


def test_control_from_the_page_needs_the_token(page) -> None:
    port = free_udp_port()
    with dashboard(port, "--control") as (url, _):
        base = url.split("?")[0]
        page.goto(base)  # without the token
        page.locator("#control").wait_for(state="visible", timeout=WAIT_MS)
        page.click("#start")
        page.wait_for_function("document.querySelector('#run-state').textContent"
                               ".startsWith('401')", timeout=WAIT_MS)
        page.goto(url)  # with it
        page.locator("#case option").first.wait_for(state="attached", timeout=WAIT_MS)
        page.select_option("#clock", "lockstep")
        page.fill("#duration", "3")
        page.click("#start")
        page.wait_for_function("(window.dashboard.data.t || []).length > 20", timeout=WAIT_MS)
        page.click("#stop")
        page.wait_for_function("document.querySelector('#run-state').textContent"
                               " === 'not running'", timeout=WAIT_MS)


ANSWERED = """name => {  // the write's answer is in the page, whichever it is
    const cell = document.querySelector(`#cal tr[data-cal="${name}"] .cal-answer`);
    return cell.classList.contains("ok") || cell.classList.contains("bad");
}"""


def test_a_calibration_written_from_the_page_is_read_back_from_the_ecu(page, tmp_path) -> None:
    port, secret = free_udp_port(), secret_file(tmp_path)
    with dashboard(port, "--control", "--uds-secret-file", str(secret)) as (url, _), \
            calibratable_run(port, secret):
        page.goto(url)
        sigma = page.locator("#cal tr[data-cal='smc.sigma']")
        page.click("#cal-read")  # the run came after the page's first read
        page.wait_for_function("document.querySelector('#cal-state').textContent"
                               ".startsWith('read at')", timeout=WAIT_MS)
        configured = load_config().controllers.surface.sigma_rad_s
        assert sigma.locator(".cal-value").inner_text() == f"{configured:.3f} rad/s"
        assert sigma.locator("input").get_attribute("max") == "100"  # the catalogue's limits
        sigma.locator("input").fill("1.375")
        sigma.locator("button").click()
        page.wait_for_function(ANSWERED, arg="smc.sigma", timeout=WAIT_MS)
        assert sigma.locator(".cal-answer").inner_text() == "written, read back 1.375 rad/s"
        assert sigma.locator(".cal-value").inner_text() == "1.375 rad/s"

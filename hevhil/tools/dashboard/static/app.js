// hevhil dashboard page: one websocket, rows appended to column arrays, uPlot redraws.
// window.dashboard holds what tests and benchmarks read (data, updates, latency).
"use strict";

const $ = (id) => document.getElementById(id);
const dashboard = (window.dashboard = { data: {}, updates: 0, latency: [], view: null });
const COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#17becf"];
const BAND_COLORS = {  // by value of the DBC's value tables
  DriveMode: ["#bcd7f0", "#ffd27f", "#f4a6a6", "#c9a6e8", "#a6e0d0", "#6cb96a", "#e34a4a", "#999"],
  ClutchState: ["#dddddd", "#ffb347", "#4f9a4c"],
};
const PLOT_HZ = 10, TABLE_HZ = 5;
let config = null, plots = [], windowS = 20, redrawPending = false, lastPlot = 0, lastTables = 0;
let newestRows = null;

// ---- plots ------------------------------------------------------------------------------
function line(label, column, color, extra = {}) {
  return { label, column, stroke: color, width: 1.5, spanGaps: false, ...extra };
}

function limitLines(limits) {  // the comfort limits, drawn across the jerk plot
  return (u) => {
    const ctx = u.ctx;
    ctx.save();
    ctx.setLineDash([6, 4]);
    ctx.font = `${11 * devicePixelRatio}px sans-serif`;
    ctx.textAlign = "left";
    ctx.textBaseline = "bottom";
    for (const [value, name, color] of limits) {
      for (const v of [value, -value]) {
        const y = u.valToPos(v, "y", true);
        if (y < u.bbox.top || y > u.bbox.top + u.bbox.height) continue;
        ctx.strokeStyle = color; ctx.fillStyle = color;
        ctx.beginPath(); ctx.moveTo(u.bbox.left, y); ctx.lineTo(u.bbox.left + u.bbox.width, y);
        ctx.stroke();
        if (v > 0) ctx.fillText(`${name} ${value}`, u.bbox.left + 4, y - 3);
      }
    }
    ctx.restore();
  };
}

function drawBands(u) {  // drive mode in the top half, clutch state in the bottom half
  const ctx = u.ctx, xs = u.data[0], { top, height } = u.bbox;
  [[1, "DriveMode", top], [2, "ClutchState", top + height / 2]].forEach(([series, name, y]) => {
    const h = height / 2, colors = BAND_COLORS[name];
    const values = u.data[series];
    let start = 0;
    for (let i = 1; i <= xs.length; i++) {
      if (i < xs.length && values[i] === values[start]) continue;
      if (values[start] !== null && values[start] !== undefined) {
        const x0 = u.valToPos(xs[start], "x", true);
        const x1 = u.valToPos(xs[Math.min(i, xs.length - 1)], "x", true);
        ctx.fillStyle = colors[values[start]] || "#999";
        ctx.fillRect(x0, y, Math.max(1, x1 - x0), h - 1);
      }
      start = i;
    }
  });
}

function makePlot(el, series, opts = {}) {
  const width = Math.min(780, window.innerWidth - 380);
  const u = new uPlot({
    width, height: opts.height || 150, cursor: { sync: { key: "hevhil" } },
    legend: { show: opts.legend !== false, live: false },  // no DOM work on every redraw
    scales: { x: { time: false }, ...(opts.scales || {}) },
    axes: [{ label: "t (s)", size: 30 }, ...(opts.axes || [{}])],
    series: [{ label: "t" }, ...series],
    hooks: opts.hooks || {},
  }, [[], ...series.map(() => [])], el);
  plots.push({ u, columns: ["t", ...series.map((s) => s.column)] });
}

function buildPlots() {
  makePlot($("plot-speeds"), [
    line("engine", "EngineSpeed", COLORS[1]), line("motor (driven plate)", "MotorSpeed", COLORS[0]),
    line("engine target (ECU_Status)", "EngineSpeedTarget", COLORS[1], { dash: [4, 4], width: 1 }),
  ]);
  makePlot($("plot-torques"), [
    line("engine cmd", "EngineTorqueReq", COLORS[1]), line("motor cmd", "MotorTorqueReq", COLORS[0]),
    line("clutch transmitted", "ClutchTorque", COLORS[2]),
    line("clutch force cmd (N)", "ClutchForceReq", COLORS[4], { scale: "N", width: 1 }),
  ], { axes: [{}, { scale: "N", side: 1, size: 60, grid: { show: false } }] });
  const target = config.drive_cycle
    ? "the scenario's drive cycle at the Step-counted time (--config; not on the bus)"
    : "not on the bus";
  $("target-note").textContent = target;
  makePlot($("plot-vehicle"), [
    line("vehicle", "VehicleSpeed", COLORS[0]),
    line("target (drive cycle)", "TargetSpeed", COLORS[2], { dash: [5, 4], width: 1 }),
  ]);
  makePlot($("plot-jerk"), [line("jerk", "Jerk", COLORS[3])], {
    scales: { y: { range: (u, lo, hi) => [Math.min(lo, -20), Math.max(hi, 20)] } },
    hooks: { draw: [limitLines([[10, "Germany", "#d98b00"], [17.64, "China", "#c0262d"]])] },
  });
  makePlot($("plot-bands"), [
    { label: "drive mode", column: "DriveMode", show: false },
    { label: "clutch", column: "ClutchState", show: false },
  ], { height: 70, legend: false, scales: { y: { range: [0, 1] } },
       axes: [{ show: false }], hooks: { drawClear: [drawBands] } });
  const legend = [];
  for (const [signal, title] of [["DriveMode", "drive mode: "], ["ClutchState", " clutch: "]]) {
    legend.push(title);
    Object.entries(config.bands[signal]).forEach(([v, name]) =>
      legend.push(`<span style="background:${BAND_COLORS[signal][v] || "#999"}">${name}</span>`));
  }
  $("band-legend").innerHTML = legend.join("");
}

function appendRows(rows, clear) {
  const data = dashboard.data;
  if (clear) config.columns.forEach((c) => (data[c] = []));
  for (const row of rows) config.columns.forEach((c, i) => data[c].push(row[i]));
  const t = data.t, keepFrom = t.length ? t[t.length - 1] - config.history_s : 0;
  let drop = 0;
  while (drop < t.length && t[drop] < keepFrom) drop++;
  if (drop) config.columns.forEach((c) => data[c].splice(0, drop));
}

function redraw() {
  const t = dashboard.data.t;
  const end = t.length ? t[t.length - 1] : windowS, start = end - windowS;
  for (const { u, columns } of plots) {
    u.batch(() => {
      u.setData(columns.map((c) => dashboard.data[c]), false);
      u.setScale("x", { min: start, max: Math.max(end, start + 1) });
    });
  }
}

// ---- tables ---------------------------------------------------------------------------
const fmt = (v, digits = 1) => (v === null || v === undefined ? "-" : Number(v).toFixed(digits));

function fillRows(tbody, rows) {  // rows: arrays of [text, className]; rebuilt only on size change
  if (tbody.rows.length !== rows.length) {
    tbody.innerHTML = rows.map((r) => `<tr>${r.map(() => "<td></td>").join("")}</tr>`).join("");
  }
  rows.forEach((r, i) => r.forEach(([text, cls], j) => {
    const cell = tbody.rows[i].cells[j];
    if (cell.textContent !== String(text)) cell.textContent = text;
    if (cell.className !== (cls || "")) cell.className = cls || "";  // no restyle when unchanged
  }));
}

function showMessages(messages) {
  fillRows($("messages").tBodies[0], messages.map((m) => {
    const late = m.rate_hz !== null && Math.abs(m.rate_hz / m.dbc_hz - 1) > 0.2;
    const errs = ["counter", "crc", "timeout", "dlc", "range"]
      .map((k) => [m.errors[k], m.errors[k] ? "bad" : "dim"]);
    return [[m.id], [m.name], [m.frames], [fmt(m.rate_hz), late ? "bad" : ""], [fmt(m.dbc_hz)],
      [fmt(m.age_ms, 0)], [m.status, m.status === "ok" ? "ok" : "bad"], ...errs];
  }));
}

function showNodes(nodes) {
  const flags = (n) => [n.flags.length ? n.flags.join(", ") : "-", n.flags.length ? "bad" : ""];
  const dbc = (n) => [n.dbc_same === null ? "-" : n.dbc_same ? "same" : "DIFFERS",
    n.dbc_same === false ? "bad" : ""];
  const p = nodes.plant, e = nodes.ecu;
  fillRows($("nodes").tBodies[0], [
    [["plant"], [p.lateness_max_ms === null ? "-" : `${p.lateness_max_ms} ms`], [fmt(p.overruns, 0)],
      flags(p), [p.engine_on ? "engine on" : "engine off"], dbc(p)],
    [["ECU"], ["not on the bus", "dim"], [fmt(e.overruns, 0)], flags(e),
      [`${e.drive_mode}, case ${e.case}`, e.safe ? "bad" : ""], dbc(e)],
  ]);
}

function showEvents(events) {
  const list = $("events");
  if (list.childElementCount === events.length && dashboard.eventsShown === events.at(-1)?.wall_s) return;
  dashboard.eventsShown = events.at(-1)?.wall_s;
  list.innerHTML = events.slice(-50).reverse().map((e) =>
    `<li${e.failed ? ' class="bad"' : ""}>${e.t === null ? "" : `t=${e.t.toFixed(2)} s: `}${e.text}</li>`).join("");
}

function showSignals(signals) {
  const box = $("signals");
  if (!box.childElementCount) {  // one table per message, one cell per signal
    const byMessage = {};
    Object.keys(signals).forEach((key) => {
      const [message, signal] = key.split(".");
      (byMessage[message] ||= []).push(signal);
    });
    box.innerHTML = Object.entries(byMessage).map(([m, names]) =>
      `<table><caption>${m}</caption>${names.map((s) =>
        `<tr><td>${s}</td><td data-signal="${m}.${s}"></td></tr>`).join("")}</table>`).join("");
    dashboard.cells = {};
    box.querySelectorAll("[data-signal]").forEach((c) => (dashboard.cells[c.dataset.signal] = c));
  }
  for (const [key, text] of Object.entries(signals)) {
    const cell = dashboard.cells[key];
    if (cell && cell.textContent !== text) cell.textContent = text;
  }
}

function show(view) {
  dashboard.view = view;
  $("bus").textContent = `bus ${view.bus}`;
  $("rate").textContent = `${view.frames} frames, ${view.frames_per_s.toFixed(0)} frames/s` +
    (view.reader_lag_ms > 20 ? `, read ${view.reader_lag_ms.toFixed(0)} ms behind the bus` : "");
  $("time").textContent = view.t === null ? "run time unknown" : `t = ${view.t.toFixed(2)} s` +
    (view.pace === null ? "" : `, playing at ${view.pace.toFixed(1)}x real time`);
  $("silent").hidden = !view.silent;
  $("silent").textContent = view.silent || "";
  showMessages(view.messages);
  showNodes(view.nodes);
  showEvents(view.events);
}

// ---- control (--control only) ----------------------------------------------------------
const token = () => new URLSearchParams(location.search).get("token") || $("token").value;

async function request(path, body) {  // [HTTP status (0: no answer), the JSON answer]
  try {
    const response = await fetch(path, {
      method: body ? "POST" : "GET", headers: { Authorization: `token ${token()}`,
        "Content-Type": "application/json" }, body: body ? JSON.stringify(body) : undefined });
    return [response.status, await response.json()];
  } catch (error) {
    return [0, { error: `the dashboard did not answer (${error.message})` }];
  }
}

async function api(path, body) {
  const [status, answer] = await request(path, body);
  $("run-state").textContent = status === 200 ? (answer.running ? "running" : "not running")
    : (status ? `${status}: ${answer.error}` : answer.error);
  if (status === 200) $("run-output").textContent = answer.output.join("\n");
  return status === 200 ? answer : {};
}

async function setUpControl() {
  $("control").hidden = false;
  $("token-box").hidden = !!new URLSearchParams(location.search).get("token");
  const status = await api("/api/control");
  if (!status.cases) return;
  $("case").innerHTML = status.cases.map((c) => `<option>${c}</option>`).join("");
  $("case").value = "III";
  $("clock").innerHTML = status.clocks.map((c) => `<option>${c}</option>`).join("");
  $("plan").innerHTML += status.plans.map((p) => `<option>${p}</option>`).join("");
  $("start").onclick = () => api("/api/run", { case: $("case").value, clock: $("clock").value,
    duration: $("duration").value, plan: $("plan").value });
  $("stop").onclick = () => api("/api/stop", {});
  setInterval(() => api("/api/control"), 1000);
}

// ---- calibration (--control only): the ECU's parameters, read and written over UDS -------
const calRow = (name) => document.querySelector(`#cal tr[data-cal="${name}"]`);

function buildCalibration(parameters) {
  $("cal").tBodies[0].innerHTML = parameters.map((p) => `<tr data-cal="${p.name}">
    <td>${p.did}</td><td>${p.name}</td><td class="cal-value">-</td>
    <td>${p.min} to ${p.max} ${p.unit}</td>
    <td><input type="number" min="${p.min}" max="${p.max}" step="${p.step}"> ${p.unit}</td>
    <td><button>write</button></td><td class="cal-answer"></td></tr>`).join("");
  for (const p of parameters) {
    calRow(p.name).querySelector("button").onclick = () => writeCalibration(p);
  }
}

async function readCalibration() {
  $("cal-state").textContent = "reading…";
  const [status, answer] = await request("/api/calibration");
  if (status !== 200) {
    $("cal-state").textContent = status ? `${status}: ${answer.error}` : answer.error;
    $("cal-state").className = "bad";
    return;
  }
  if (!$("cal").tBodies[0].rows.length) buildCalibration(answer.parameters);
  for (const p of answer.parameters) {
    calRow(p.name).querySelector(".cal-value").textContent = p.text ?? "-";
  }
  $("cal-state").textContent = answer.error || `read at ${new Date().toLocaleTimeString()}`;
  $("cal-state").className = answer.error ? "bad" : "";
}

async function writeCalibration(p) {
  const row = calRow(p.name), said = row.querySelector(".cal-answer");
  said.textContent = "writing…";
  said.classList.remove("ok", "bad");
  const [status, answer] = await request("/api/calibrate",
    { name: p.name, value: row.querySelector("input").value });
  if (answer.text !== undefined) row.querySelector(".cal-value").textContent = answer.text;
  const queued = answer.text !== undefined && Math.abs(answer.value - answer.written) > p.step / 2;
  said.textContent = answer.error ? (status === 400 ? `400: ${answer.error}` : answer.error)
    : queued ? "accepted: in effect from the ECU's next control step (read again)"
      : `written, read back ${answer.text}`;
  said.classList.add(answer.error ? "bad" : "ok");
}

function setUpCalibration() {
  $("calibration").hidden = false;
  $("cal-read").onclick = readCalibration;
  readCalibration();
}

// ---- the stream -------------------------------------------------------------------------
function connect() {
  const ws = new WebSocket(`ws://${location.host}/ws`);
  ws.onmessage = (event) => {
    const message = JSON.parse(event.data);
    if (message.config) {
      config = message.config;
      if (!plots.length) buildPlots();
      appendRows([], true);
      if (config.control) {
        setUpControl();
        setUpCalibration();
      }
      return;
    }
    appendRows(message.rows, message.clear);
    if (message.rows.length) newestRows = message.newest_frame_s;
    // Plots at most PLOT_HZ and the tables at TABLE_HZ (each redraw costs the browser CPU on
    // the nodes' cores); the signal values follow every update.
    const now = performance.now();
    // (three quarters of the period: updates come every 50 ms with some jitter)
    if (!redrawPending && now - lastPlot >= 750 / PLOT_HZ) {
      redrawPending = true;
      lastPlot = now;
      requestAnimationFrame(() => {
        redrawPending = false;
        redraw();
        // frame to screen: the newest frame's receive time to the animation frame after the
        // one that painted it into the plots
        const newest = newestRows;  // of the frames the redrawn rows came from
        newestRows = null;
        if (newest !== null) requestAnimationFrame(() => {
          dashboard.latency.push(Date.now() / 1000 - newest);
          if (dashboard.latency.length > 5000) dashboard.latency.shift();
        });
      });
    }
    if (now - lastTables >= 750 / TABLE_HZ) {
      lastTables = now;
      show(message);
    }
    showSignals(message.signals);
    dashboard.updates++;
  };
  ws.onclose = () => {
    $("silent").hidden = false;
    $("silent").textContent = "the dashboard process is gone (reload once it runs again)";
  };
}

$("window").onchange = (e) => { windowS = +e.target.value; redraw(); };
connect();

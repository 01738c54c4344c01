// singletrack drive: the page. Sends raw device snapshots, keeps the server's output frames for the
// 3D view (view3d.js) and the head-up display (hud.js), and draws the gauges panel in Canvas 2D.
// No build step, nothing fetched from elsewhere.
"use strict";
(() => {
  const S = (window.singletrack = {
    telemetry: null, // latest output frame keyed by the output column names
    inputs: null, // the cockpit inputs applied for it, keyed by the input names
    connected: false,
    role: null, // "driver" or "spectator"
    config: null,
    frames: 0, // output frames received
    fps: 0, // page drawing rate over the last second
    session: null, // laps, cones, devices of the latest frame
  });
  // the page's state as outside checks read it (names fixed: docs/drive.md "The page's hooks")
  Object.defineProperties(S, {
    view: { enumerable: true, get: () => (S.view3d ? S.view3d.camera : null) }, // "driver" | "chase" | "top"
    paused: { enumerable: true, get: () => !!(S.session && S.session.paused) },
    offTrack: { enumerable: true, get: () => !!(S.session && S.session.off_track) },
    frameTimeMs: { enumerable: true, get: () => (S.view3d ? S.view3d.lastFrameMs : null) }, // the last 3D frame's render
  });
  S.setView = (name) => {
    if (!S.view3d || !S.view3d.cameras.includes(name)) return false;
    S.view3d.camera = name;
    return true;
  };
  // the per-run token the server wrote into this page: every POST and the stream carry it
  const token = document.querySelector('meta[name="singletrack-token"]').content;
  const HEADERS = { "Content-Type": "application/json", "X-Singletrack-Token": token };
  const tab = (crypto.randomUUID && crypto.randomUUID()) || String(Math.random()).slice(2) + String(Date.now());
  const DRIVE_KEYS = new Set(["ArrowUp", "ArrowDown", "ArrowLeft", "ArrowRight", "Space", "KeyR", "KeyD", "KeyN",
    "KeyM", "KeyA", "KeyZ", "KeyC", "KeyK", "Backspace", "KeyP"]); // KeyP: pause, handled by the server
  const VIEW_KEYS = { Digit1: "chase", Digit2: "driver", Digit3: "top" };
  const keys = new Set();
  let seq = 0, inflight = 0, focused = true, lastMsgAt = 0, es = null, retryTimer = null;
  let cfg = null, outIdx = {}, padIds = [];
  const TRACE_S = 10;
  const CONTROLS_EVERY_MS = 16;
  const trace = { t: [], v: [], ay: [], r: [], af: [], ar: [], sf: [], sr: [] };
  const $ = (id) => document.getElementById(id);
  const os = /win/i.test(navigator.platform) ? "windows" : /mac/i.test(navigator.platform) ? "mac" : "linux";

  // ------------------------------------------------------------------ controls out
  const isActive = () => !document.hidden && focused;
  function pads() {
    const out = [];
    const list = navigator.getGamepads ? navigator.getGamepads() : [];
    for (const g of list || []) {
      if (!g || g.connected === false) continue;
      out.push({
        id: String(g.id), mapping: String(g.mapping || ""),
        axes: Array.from(g.axes || [], (a) => Math.max(-1.5, Math.min(1.5, Number(a) || 0))),
        buttons: Array.from(g.buttons || [], (b) => Math.max(0, Math.min(1, typeof b === "object" ? Number(b.value) || (b.pressed ? 1 : 0) : Number(b) || 0))),
      });
    }
    return out;
  }
  function sendControls() {
    if (S.role !== "driver" || inflight >= 2) return;
    const p = pads();
    padIds = p.map((x) => x.id);
    const body = JSON.stringify({ tab, seq: ++seq, active: isActive(), keys: [...keys], pads: p, os });
    inflight++;
    fetch("/api/controls", { method: "POST", body, headers: HEADERS })
      .then((r) => { if (r.status === 409) becomeSpectator(); })
      .catch(() => {})
      .finally(() => { inflight--; });
  }
  function release() {
    keys.clear();
    try {
      fetch("/api/release", { method: "POST", body: JSON.stringify({ tab }), headers: HEADERS, keepalive: true }).catch(() => {});
    } catch (e) { /* closing */ }
  }
  window.addEventListener("keydown", (e) => {
    if (e.code === "KeyH" && !e.repeat) { toggle("help"); return; }
    if (e.code === "Escape") { hide("help"); hide("devices"); return; }
    const view = S.view3d;
    if (e.code === "Equal" || e.code === "NumpadAdd") { if (view) view.zoom *= 1.15; return; }
    if (e.code === "Minus" || e.code === "NumpadSubtract") { if (view) view.zoom /= 1.15; return; }
    const typing = e.target instanceof HTMLInputElement; // a digit typed in the devices dialog is not a view key
    if (e.code === "KeyV" && !e.repeat && !typing) { if (view) view.next(); return; }
    if (VIEW_KEYS[e.code] && !e.repeat && !typing) { if (view) view.camera = VIEW_KEYS[e.code]; return; }
    if (e.code === "KeyG" && !e.repeat && !typing) { togglePanel(); return; }
    if (!DRIVE_KEYS.has(e.code)) return;
    e.preventDefault();
    if (!keys.has(e.code)) { keys.add(e.code); sendControls(); }
  });
  window.addEventListener("keyup", (e) => {
    if (!DRIVE_KEYS.has(e.code)) return;
    e.preventDefault();
    keys.delete(e.code);
    sendControls();
  });
  window.addEventListener("blur", () => { focused = false; keys.clear(); sendControls(); });
  window.addEventListener("focus", () => { focused = true; sendControls(); });
  document.addEventListener("visibilitychange", () => { if (document.hidden) keys.clear(); sendControls(); });
  window.addEventListener("pagehide", release);
  document.addEventListener("freeze", release);
  $("world").addEventListener("wheel", (e) => {
    e.preventDefault();
    if (S.view3d) S.view3d.zoom *= e.deltaY < 0 ? 1.12 : 1 / 1.12;
  }, { passive: false });

  // ------------------------------------------------------------------ frames in
  function becomeSpectator() {
    S.role = "spectator";
    show("taken");
  }
  function connect() {
    if (es) es.close();
    es = new EventSource("/api/stream?tab=" + encodeURIComponent(tab) + "&token=" + encodeURIComponent(token));
    es.addEventListener("hello", (e) => {
      const h = JSON.parse(e.data);
      S.role = h.role;
      if (h.owner) { hide("taken"); } else {
        show("taken");
        clearTimeout(retryTimer);
        retryTimer = setTimeout(connect, 2000); // take over once the car is free
      }
    });
    es.onmessage = (e) => onFrame(JSON.parse(e.data));
    es.onerror = () => {
      S.connected = false;
      if (es.readyState === EventSource.CLOSED) { clearTimeout(retryTimer); retryTimer = setTimeout(connect, 2000); } // refused (busy): try again
    };
  }
  function onFrame(m) {
    const names = cfg.outputs, tel = {};
    for (let i = 0; i < names.length; i++) tel[names[i]] = m.y[i];
    const inp = {};
    for (let i = 0; i < cfg.inputs.length; i++) inp[cfg.inputs[i]] = m.u[i];
    if (S.telemetry && tel.distance_m < S.telemetry.distance_m - 1e-9 && S.view3d) S.view3d.reset();
    S.telemetry = tel;
    S.inputs = inp;
    S.session = { laps: m.laps, lap_s: m.lap_s, lap_done: m.lap_done, cones_hit: m.cones_hit, devices: m.devices,
      input_lost: m.input_lost, controlled: m.controlled, bad: m.bad, flags: m.flags,
      off_track: m.off_track, lap_valid: m.lap_valid, paused: m.paused, best_lap_s: m.best_lap_s, delta_s: m.delta_s,
      ghost: m.ghost, surface_front: m.surface_front, surface_rear: m.surface_rear, laps_valid: m.laps_valid || [] };
    S.frames++;
    S.connected = true;
    lastMsgAt = performance.now();
    addTrace(tel);
    window.dispatchEvent(new CustomEvent("singletrack-frame", { detail: tel }));
  }
  function addTrace(t) {
    const get = (n) => (n in t ? t[n] : NaN);
    trace.t.push(t.time_s); trace.v.push(t.vx_mps); trace.ay.push(t.ay_mps2); trace.r.push(t.yaw_rate_dps);
    trace.af.push(t.alpha_front_deg); trace.ar.push(t.alpha_rear_deg);
    trace.sf.push(get("slip_ratio_front")); trace.sr.push(get("slip_ratio_rear"));
    while (trace.t.length && (trace.t[0] < t.time_s - TRACE_S || trace.t[0] > t.time_s)) for (const k in trace) trace[k].shift();
  }

  // ------------------------------------------------------------------ drawing: gauges, bars, traces
  const gauges = $("gauges").getContext("2d"), bars = $("bars").getContext("2d"), traces = $("traces").getContext("2d");
  function dial(g, cx, cy, r, value, max, step, label, unit, redFrom) {
    const a0 = 0.75 * Math.PI, a1 = 2.25 * Math.PI, ang = (v) => a0 + ((a1 - a0) * Math.max(0, Math.min(max, v))) / max;
    g.lineWidth = 8; g.strokeStyle = "#333"; g.beginPath(); g.arc(cx, cy, r, a0, a1); g.stroke();
    if (redFrom !== undefined) { g.strokeStyle = "#c62828"; g.beginPath(); g.arc(cx, cy, r, ang(redFrom), a1); g.stroke(); }
    g.fillStyle = "#ccc"; g.font = "11px system-ui"; g.textAlign = "center"; g.textBaseline = "middle";
    for (let v = 0; v <= max + 1e-9; v += step) {
      const an = ang(v);
      g.strokeStyle = "#aaa"; g.lineWidth = 2; g.beginPath();
      g.moveTo(cx + (r - 6) * Math.cos(an), cy + (r - 6) * Math.sin(an)); g.lineTo(cx + (r + 4) * Math.cos(an), cy + (r + 4) * Math.sin(an)); g.stroke();
      g.fillText(unit === "rpm" ? String(v / 1000) : String(v), cx + (r - 20) * Math.cos(an), cy + (r - 20) * Math.sin(an));
    }
    const an = ang(value);
    g.strokeStyle = "#ff5252"; g.lineWidth = 3; g.beginPath(); g.moveTo(cx, cy); g.lineTo(cx + (r - 8) * Math.cos(an), cy + (r - 8) * Math.sin(an)); g.stroke();
    g.fillStyle = "#fff"; g.font = "600 20px system-ui"; g.fillText(unit === "rpm" ? Math.round(value) : Math.round(value), cx, cy + r * 0.45);
    g.font = "11px system-ui"; g.fillStyle = "#aaa"; g.fillText(label, cx, cy + r * 0.72);
  }
  function gearText(t, u) {
    const gear = Math.round(t.gear), gs = gear < 0 ? "R" : gear === 0 ? "N" : String(gear);
    if (!u) return [gs, ""];
    if (u.gear_type_switch > 0.5) {
      const sel = u.automatic_gear;
      return [gs, sel < 0 ? "R" : sel === 0 ? "N" : sel >= 6 ? "D" : "D" + sel];
    }
    return [gs, "M " + (u.manual_gear_stick < 0 ? "R" : u.manual_gear_stick === 0 ? "N" : String(u.manual_gear_stick))];
  }
  function drawGauges() {
    const g = gauges, t = S.telemetry, W = 420, H = 250;
    g.clearRect(0, 0, W, H);
    if (!t || !cfg) return;
    const kmh = Math.abs(Math.hypot(t.vx_mps, t.vy_mps)) * 3.6;
    dial(g, 105, 115, 92, kmh, 260, 20, "km/h", "kmh");
    const maxRpm = Math.ceil((cfg.vehicle.max_speed_rpm + 500) / 1000) * 1000;
    dial(g, 315, 115, 92, t.engine_speed_rpm, maxRpm, 1000, "rpm x1000", "rpm", cfg.vehicle.max_speed_rpm);
    const [gear, sel] = gearText(t, S.inputs);
    g.fillStyle = "#fff"; g.font = "700 34px system-ui"; g.textAlign = "center"; g.fillText(gear, 210, 215);
    g.font = "600 13px system-ui"; g.fillStyle = "#9ad"; g.fillText(sel, 210, 242);
    g.font = "12px system-ui"; g.fillStyle = "#ccc"; g.textAlign = "left";
    g.fillText(`${Math.hypot(t.vx_mps, t.vy_mps).toFixed(1)} m/s`, 6, 242);
    g.textAlign = "right"; g.fillText(`${t.engine_torque_nm.toFixed(0)} N m`, 414, 242);
  }
  function drawBars() {
    const g = bars, u = S.inputs, W = 420;
    g.clearRect(0, 0, W, 120);
    if (!u) return;
    const bar = (i, label, v, color) => {
      const y = 6 + i * 22;
      g.fillStyle = "#aaa"; g.font = "12px system-ui"; g.textAlign = "left"; g.textBaseline = "middle"; g.fillText(label, 4, y + 8);
      g.fillStyle = "#2a2f36"; g.fillRect(80, y, 330, 16); g.fillStyle = color; g.fillRect(80, y, 330 * Math.max(0, Math.min(1, v)), 16);
    };
    bar(0, "throttle", u.throttle_pedal, "#43a047");
    bar(1, "brake", u.brake_pedal, "#e53935");
    bar(2, "clutch", u.clutch_pedal, "#fb8c00");
    bar(3, "handbrake", u.handbrake, "#8e24aa");
    const y = 6 + 4 * 22;
    g.fillStyle = "#aaa"; g.fillText("steering", 4, y + 8);
    g.fillStyle = "#2a2f36"; g.fillRect(80, y, 330, 16);
    const c = 245, s = u.steering_wheel; // + = left: drawn to the left of the centre
    g.fillStyle = "#1e88e5"; g.fillRect(s > 0 ? c - 165 * s : c, y, 165 * Math.abs(s), 16);
    g.fillStyle = "#fff"; g.fillRect(c - 1, y - 2, 2, 20);
  }
  function plot(g, x0, y0, w, h, series, range, label) {
    g.fillStyle = "#1a1e23"; g.fillRect(x0, y0, w, h);
    g.strokeStyle = "#333"; g.beginPath(); g.moveTo(x0, y0 + h / 2); g.lineTo(x0 + w, y0 + h / 2); g.stroke();
    const tn = trace.t.length ? trace.t[trace.t.length - 1] : 0;
    let lo = range[0], hi = range[1];
    for (const [arr] of series) for (const v of arr) if (isFinite(v)) { if (v < lo) lo = v; if (v > hi) hi = v; }
    series.forEach(([arr, color]) => {
      g.strokeStyle = color; g.lineWidth = 1.4; g.beginPath();
      let started = false;
      for (let i = 0; i < arr.length; i++) {
        if (!isFinite(arr[i])) { started = false; continue; }
        const px = x0 + w - ((tn - trace.t[i]) / TRACE_S) * w, py = y0 + h - ((arr[i] - lo) / (hi - lo || 1)) * h;
        if (started) g.lineTo(px, py); else { g.moveTo(px, py); started = true; }
      }
      g.stroke();
    });
    g.fillStyle = "#bbb"; g.font = "11px system-ui"; g.textAlign = "left"; g.textBaseline = "top"; g.fillText(label, x0 + 4, y0 + 2);
    g.textAlign = "right"; g.fillText(`${hi.toFixed(1)} / ${lo.toFixed(1)}`, x0 + w - 4, y0 + 2);
  }
  function drawTraces() {
    const g = traces, H = Math.max(60, traces.canvas.clientHeight);
    if (traces.canvas.height !== H) traces.canvas.height = H;
    g.clearRect(0, 0, 420, H);
    const hasKappa = trace.sf.some(isFinite) || trace.sr.some(isFinite);
    const rows = [
      [[[trace.v, "#4fc3f7"]], [0, 5], "speed m/s"],
      [[[trace.ay, "#ffb74d"]], [-2, 2], "a_y m/s²"],
      [[[trace.r, "#aed581"]], [-10, 10], "yaw rate deg/s"],
      [[[trace.af, "#e57373"], [trace.ar, "#ba68c8"]], [-2, 2], "slip angle front (red) rear (violet) deg"],
    ];
    if (hasKappa) rows.push([[[trace.sf, "#e57373"], [trace.sr, "#ba68c8"]], [-0.05, 0.05], "slip ratio front rear"]);
    const h = Math.floor(H / rows.length) - 4;
    rows.forEach((r, i) => plot(g, 0, i * (h + 4), 420, h, r[0], r[1], r[2]));
  }
  function light(id, cls) { const el = $(id); el.className = "light" + (cls ? " " + cls : ""); }
  function drawStatus() {
    const t = S.telemetry, u = S.inputs, s = S.session;
    light("l-conn", S.connected ? "on" : "alarm");
    if (!t) return;
    light("l-key", u && u.contact_key > 0.5 ? "on" : "");
    light("l-engine", t.engine_speed_rpm > 300 ? "on" : "");
    light("l-lost", s && s.input_lost ? "alarm" : "");
    for (const [id, word] of [["l-abs", "abs"], ["l-tcs", "tcs"]]) {
      const col = cfg.outputs.find((n) => n.startsWith(word + "_"));
      if (col) { $(id).classList.remove("hidden"); light(id, t[col] > 0.5 ? "warn" : ""); }
    }
    if (s) {
      $("lap-now").textContent = `${cfg.track.closed ? "lap" : "run"} ${s.lap_s.toFixed(2)} s` + (s.lap_done ? " (finished: Backspace to retry)" : "");
      $("lap-list").textContent = s.laps.map((x, i) => `${i + 1}: ${x.toFixed(2)} s` + (s.laps_valid[i] === false ? " (invalid)" : "")).join("   ");
      $("cones").textContent = `cones hit: ${s.cones_hit.length} of ${cfg.track.cones_m.length}`;
      $("devices-line").textContent = s.devices.length ? s.devices.map((d) => `${d.profile}${d.calibrated ? " (calibrated)" : ""}`).join(", ") : "keyboard";
    }
  }
  S.drawStatus = drawStatus; // the tests draw a session of their own

  // ------------------------------------------------------------------ overlays, devices and calibration
  function show(id) { $(id).classList.remove("hidden"); }
  function hide(id) { $(id).classList.add("hidden"); }
  function toggle(id) { $(id).classList.toggle("hidden"); }
  function togglePanel() { toggle("panel"); }
  document.querySelectorAll("[data-close]").forEach((b) => b.addEventListener("click", () => hide(b.dataset.close)));
  $("b-help").addEventListener("click", () => toggle("help"));
  $("b-panel").addEventListener("click", togglePanel);
  $("b-devices").addEventListener("click", () => { renderDevices(); show("devices"); });
  const CAL_STEPS = [
    ["rest", "Release every pedal and centre the wheel (or stick)."],
    ["throttle", "Press the throttle fully and hold it."],
    ["brake", "Press the brake fully and hold it."],
    ["clutch", "Press the clutch fully and hold it (skip if there is none)."],
    ["left", "Turn the wheel to full left lock and hold it."],
    ["right", "Turn the wheel to full right lock and hold it."],
  ];
  let cal = null;
  function padById(id) { return pads().find((p) => p.id === id); }
  function renderDevices() {
    const list = $("device-list"), ps = pads();
    list.textContent = "";
    if (!ps.length) { list.textContent = "No game controller seen yet: press a button on it. The keyboard always works."; return; }
    for (const p of ps) {
      const div = document.createElement("div");
      div.className = "device";
      const info = (S.session && S.session.devices || []).find((d) => d.id === p.id);
      div.innerHTML = `<b></b><br><span class="prof"></span><br>
        dead zone <input class="dz" type="number" min="0" max="0.45" step="0.01">
        lock ° <input class="lock" type="number" min="90" max="3600" step="10">
        steering ratio <input class="ratio" type="number" min="1" max="50" step="0.5" placeholder="linear">
        <button type="button" class="save">Save</button> <button type="button" class="cal">Calibrate</button>
        <button type="button" class="forget">Forget</button>`;
      div.querySelector("b").textContent = p.id;
      div.querySelector(".prof").textContent = info ? `profile ${info.profile}${info.calibrated ? ", calibrated" : ""}` : "";
      div.querySelector(".cal").addEventListener("click", () => startCal(p.id));
      div.querySelector(".save").addEventListener("click", () => {
        const num = (sel) => { const v = div.querySelector(sel).value; return v === "" ? null : Number(v); };
        post("/api/settings", { id: p.id, settings: { steer_dead_zone: num(".dz"), pedal_dead_zone: num(".dz"), lock_deg: num(".lock"), steering_ratio: num(".ratio") } });
      });
      div.querySelector(".forget").addEventListener("click", () => post("/api/settings", { id: p.id, forget: true }));
      list.appendChild(div);
    }
  }
  function post(url, obj) {
    return fetch(url, { method: "POST", body: JSON.stringify({ tab, ...obj }), headers: HEADERS }).then((r) => r.json()).then((j) => {
      $("device-msg").textContent = j.error ? "Not saved: " + j.error : "Saved.";
      return j;
    });
  }
  function startCal(id) { cal = { id, step: 0, samples: {} }; show("calib"); $("calib-title").textContent = "Calibrating " + id; showCalStep(); }
  function showCalStep() { $("calib-step").textContent = CAL_STEPS[cal.step][1]; $("calib-skip").classList.toggle("hidden", !["throttle", "brake", "clutch"].includes(CAL_STEPS[cal.step][0])); }
  function calAdvance(take) {
    if (!cal) return;
    const p = padById(cal.id);
    if (!p) { $("device-msg").textContent = "The device went away."; cal = null; hide("calib"); return; }
    if (take) cal.samples[CAL_STEPS[cal.step][0]] = p.axes;
    cal.step++;
    if (cal.step < CAL_STEPS.length) { showCalStep(); return; }
    post("/api/calibrate", { id: cal.id, samples: cal.samples });
    cal = null; hide("calib");
  }
  $("calib-next").addEventListener("click", () => calAdvance(true));
  $("calib-skip").addEventListener("click", () => calAdvance(false));
  $("calib-cancel").addEventListener("click", () => { cal = null; hide("calib"); });

  // ------------------------------------------------------------------ the loop
  let frameCount = 0, fpsT0 = performance.now();
  function loop(now) {
    frameCount++;
    if (now - fpsT0 >= 1000) { S.fps = (frameCount * 1000) / (now - fpsT0); frameCount = 0; fpsT0 = now; }
    if (S.connected && now - lastMsgAt > 1000) S.connected = false;
    if (!S.connected && S.telemetry && now - lastMsgAt > 3000) show("offline"); else hide("offline");
    if (S.view3d) S.view3d.draw(S.telemetry, S.inputs, S.session);
    if (S.hud) S.hud.draw(S.telemetry, S.inputs, S.session);
    if (!$("panel").classList.contains("hidden")) { drawGauges(); drawBars(); drawTraces(); drawStatus(); }
    requestAnimationFrame(loop);
  }
  fetch("/api/config").then((r) => r.json()).then((c) => {
    cfg = S.config = c;
    for (let i = 0; i < c.outputs.length; i++) outIdx[c.outputs[i]] = i;
    window.dispatchEvent(new Event("singletrack-config"));
    connect();
    // controls go out on a clock of their own: a slow 3D frame must not let them go stale
    setInterval(sendControls, CONTROLS_EVERY_MS);
    requestAnimationFrame(loop);
  });
})();

// singletrack drive: the head-up display over the 3D view. What a driver reads at a glance: speed and
// gear, revs with shift lights, lap time, best and delta, the whole track with the car on it, the
// steering wheel, and the warnings (off track, paused). Draws from window.singletrack's latest frame.
"use strict";
(() => {
  const S = window.singletrack;
  const $ = (id) => document.getElementById(id);
  const SHIFT_LIGHTS = 10;
  const SHIFT_FROM = 0.72; // the first light at this fraction of the rev limit, the last at 0.97
  const SHIFT_TO = 0.97;
  const lights = $("hud-lights");
  for (let i = 0; i < SHIFT_LIGHTS; i++) lights.appendChild(document.createElement("span"));
  const mini = $("hud-map"), mctx = mini.getContext("2d"), rev = $("hud-rev"), rctx = rev.getContext("2d");
  const sw = $("hud-wheel"), sctx = sw.getContext("2d");
  let mapFit = null;

  function fmtLap(s) {
    if (!Number.isFinite(s)) return "--:--.--";
    const m = Math.floor(s / 60), r = s - 60 * m;
    return `${m}:${r < 10 ? "0" : ""}${r.toFixed(2)}`;
  }
  function gearOf(t) {
    const g = Math.round(t.gear);
    return g < 0 ? "R" : g === 0 ? "N" : String(g);
  }
  function sizeCanvas(c) { // drawn at the device's pixel ratio, laid out by CSS
    const dpr = window.devicePixelRatio || 1, W = c.clientWidth, H = c.clientHeight;
    if (c.width !== Math.round(W * dpr) || c.height !== Math.round(H * dpr)) { c.width = Math.round(W * dpr); c.height = Math.round(H * dpr); }
    const g = c.getContext("2d");
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    return [W, H];
  }

  function drawMap(t, sess) {
    const [W, H] = sizeCanvas(mini), cfg = S.config, tr = cfg.track, g = mctx;
    g.clearRect(0, 0, W, H);
    if (!mapFit || mapFit.W !== W) {
      let x0 = Infinity, x1 = -Infinity, y0 = Infinity, y1 = -Infinity;
      for (const p of tr.centre_line_m) { x0 = Math.min(x0, p[0]); x1 = Math.max(x1, p[0]); y0 = Math.min(y0, p[1]); y1 = Math.max(y1, p[1]); }
      const pad = 8 + tr.width_m, k = Math.min((W - 2 * pad) / (x1 - x0 || 1), (H - 2 * pad) / (y1 - y0 || 1));
      mapFit = { W, k, cx: (x0 + x1) / 2, cy: (y0 + y1) / 2 };
    }
    const f = mapFit, px = (x, y) => [W / 2 + (x - f.cx) * f.k, H / 2 - (y - f.cy) * f.k]; // north up
    g.fillStyle = "rgba(10,14,18,.55)"; g.fillRect(0, 0, W, H);
    for (const sf of tr.surfaces || []) {
      if (!Array.isArray(sf.polygon) || sf.polygon.length < 3) continue;
      g.fillStyle = { wet: "#3d5a73", ice: "#d8eef7", gravel: "#b89f78", grass: "#4f8a3c" }[sf.kind] || "#888";
      g.beginPath(); sf.polygon.forEach((p, i) => { const q = px(p[0], p[1]); if (i) g.lineTo(q[0], q[1]); else g.moveTo(q[0], q[1]); }); g.closePath(); g.fill();
    }
    g.strokeStyle = "#d8d8d8"; g.lineWidth = Math.max(2, tr.width_m * f.k); g.lineJoin = "round"; g.lineCap = "round";
    g.beginPath();
    tr.centre_line_m.forEach((p, i) => { const q = px(p[0], p[1]); if (i) g.lineTo(q[0], q[1]); else g.moveTo(q[0], q[1]); });
    if (tr.closed) g.closePath();
    g.stroke();
    const st = px(tr.start.x_m, tr.start.y_m);
    g.fillStyle = "#111"; g.fillRect(st[0] - 2, st[1] - 2, 4, 4);
    const dot = (x, y, colour, r) => { const q = px(x, y); g.fillStyle = colour; g.beginPath(); g.arc(q[0], q[1], r, 0, 2 * Math.PI); g.fill(); };
    if (sess && Array.isArray(sess.ghost)) dot(sess.ghost[0], sess.ghost[1], "rgba(255,255,255,.8)", 4);
    if (t) {
      dot(t.x_m, t.y_m, "#ffeb3b", 5);
      g.strokeStyle = "#111"; g.lineWidth = 1.5; g.beginPath(); const q = px(t.x_m, t.y_m); g.arc(q[0], q[1], 5, 0, 2 * Math.PI); g.stroke();
    }
  }

  function drawRev(t) {
    const [W, H] = sizeCanvas(rev), g = rctx, max = S.config.vehicle.max_speed_rpm;
    const f = t ? Math.max(0, Math.min(1.05, t.engine_speed_rpm / max)) : 0;
    g.clearRect(0, 0, W, H);
    g.fillStyle = "rgba(0,0,0,.55)"; g.fillRect(0, 0, W, H);
    g.fillStyle = f > SHIFT_TO ? "#ff1744" : f > SHIFT_FROM ? "#ffc400" : "#4caf50";
    g.fillRect(2, 2, (W - 4) * Math.min(1, f), H - 4);
    g.fillStyle = "rgba(198,40,40,.6)"; g.fillRect(2 + (W - 4) * SHIFT_TO, 0, 2, H);
    const lit = Math.round(((f - SHIFT_FROM) / (SHIFT_TO - SHIFT_FROM)) * SHIFT_LIGHTS);
    const blink = f >= SHIFT_TO && Math.floor(performance.now() / 90) % 2 === 0;
    [...lights.children].forEach((el, i) => {
      const colour = i < SHIFT_LIGHTS * 0.4 ? "g" : i < SHIFT_LIGHTS * 0.8 ? "y" : "r";
      el.className = f >= SHIFT_TO ? (blink ? "on b" : "") : i < lit ? "on " + colour : "";
    });
  }

  function drawWheel(u) {
    const [W, H] = sizeCanvas(sw), g = sctx, v = S.config.vehicle;
    const lock = v.max_road_wheel_angle_deg * v.steering_ratio;
    const deg = u ? u.steering_wheel * lock : 0, r = Math.min(W, H) / 2 - 6;
    g.clearRect(0, 0, W, H);
    g.save(); g.translate(W / 2, H / 2); g.rotate((-deg * Math.PI) / 180); // + = left = counter-clockwise
    g.strokeStyle = "#e0e0e0"; g.lineWidth = 7; g.beginPath(); g.arc(0, 0, r, 0, 2 * Math.PI); g.stroke();
    g.lineWidth = 6; g.beginPath(); g.moveTo(-r, 0); g.lineTo(r, 0); g.moveTo(0, 0); g.lineTo(0, r); g.stroke();
    g.fillStyle = "#ffc107"; g.fillRect(-4, -r - 5, 8, 10); // 12 o'clock
    g.restore();
    g.fillStyle = "#fff"; g.font = "600 12px system-ui"; g.textAlign = "center"; g.fillText(`${Math.round(deg)}°`, W / 2, H / 2 + r * 0.55);
  }

  function setText(id, text) { const el = $(id); if (el.textContent !== text) el.textContent = text; }
  function draw(t, u, sess) {
    if (!S.config) return;
    const cfg = S.config;
    if (t) {
      setText("hud-speed", String(Math.round(Math.hypot(t.vx_mps, t.vy_mps) * 3.6)));
      setText("hud-gear", gearOf(t));
    }
    if (sess) {
      const best = Number.isFinite(sess.best_lap_s) ? sess.best_lap_s : sess.laps && sess.laps.length ? Math.min(...sess.laps) : NaN;
      setText("hud-lap", `${cfg.track.closed ? "LAP" : "RUN"} ${fmtLap(sess.lap_s)}`);
      setText("hud-best", `BEST ${fmtLap(best)}`);
      const d = sess.delta_s, del = $("hud-delta");
      setText("hud-delta", Number.isFinite(d) ? `${d >= 0 ? "+" : "−"}${Math.abs(d).toFixed(2)}` : "±-.--");
      del.className = Number.isFinite(d) ? (d > 0 ? "slower" : "faster") : "";
      $("hud-invalid").classList.toggle("hidden", sess.lap_valid !== false);
      $("hud-offtrack").classList.toggle("hidden", !sess.off_track);
      $("hud-paused").classList.toggle("hidden", !sess.paused);
      const sf = [sess.surface_front, sess.surface_rear].filter((k) => k && k !== "road");
      setText("hud-surface", sf.length ? "on " + [...new Set(sf)].join(" / ") : "");
    }
    drawRev(t);
    drawWheel(u);
    drawMap(t, sess);
    const view = S.view3d ? S.view3d.camera : "no 3D";
    setText("hud-view", `${view} view (V)` + (S.role === "spectator" ? "   watching" : ""));
  }
  S.hud = { draw };
})();

// singletrack drive: the 3D view (three.js, vendored). Three cameras on one scene built from the
// track file the server sends in /api/config: the driver's eye, a chase camera, and the top-down view.
// World frame as the model's: x, y on the ground, z up; the car's body frame ISO 8855 (x forward, y left).
import * as THREE from "./vendor/three.module.js";

const S = window.singletrack;
const CAMERAS = ["chase", "driver", "top"];
const KERB_CURVATURE = 1 / 45; // corners tighter than this radius [1/m] get kerbs
const KERB_WIDTH_M = 0.9;
const KERB_BLOCK_M = 1.5; // red and white blocks this long
const DASH_ON_M = 3, DASH_OFF_M = 6; // centre line dashes, as the top-down map always drew them
const GROUND_RADIUS_M = 6000;
const CAMERA_LAG_S = 0.13; // time constant of the chase and top cameras' heading
const BODY_RGB = 0x1976d2; // the 2D view's car blue
const FRAME_TIMES = 240; // render times kept for p50 / p95
const CONE = new THREE.Color(0xff8f00), CONE_HIT = new THREE.Color(0xb71c1c);
const SURFACE_RGB = { wet: 0x3d5a73, ice: 0xd8eef7, gravel: 0xb89f78, grass: 0x4f8a3c };

function makeView(canvas, cfg) {
  const renderer = new THREE.WebGLRenderer({ canvas, antialias: !softwareGL(), powerPreference: "high-performance" });
  renderer.setClearColor(0x87b5e0);
  const scene = new THREE.Scene();
  const v = cfg.vehicle, tr = cfg.track;
  const hg = v.cg_height_m;

  // three's lights are physical (a Lambert surface gets colour x intensity / pi): these sum to about 1 on
  // a face up, so the top-down view shows the paint as it is
  scene.add(new THREE.AmbientLight(0xffffff, 0.45 * Math.PI));
  const sun = new THREE.DirectionalLight(0xffffff, 0.6 * Math.PI);
  sun.position.set(0.3, 0.2, 1.0);
  scene.add(sun);
  scene.add(sun.target);

  // ------------------------------------------------------------ sky and ground (follow the car: "infinite")
  const sky = skyDome();
  scene.add(sky);
  const ground = new THREE.Mesh(new THREE.CircleGeometry(GROUND_RADIUS_M, 64), new THREE.MeshLambertMaterial({ color: 0x3c6e3c }));
  scene.add(ground);

  // ------------------------------------------------------------ the track
  const geo = trackGeometry(tr);
  scene.add(geo.road, geo.marks, geo.kerbs, geo.start);
  const cones = coneMesh(tr);
  if (cones) scene.add(cones);
  const surfaces = surfaceMeshes(tr);
  if (surfaces) scene.add(surfaces);

  // ------------------------------------------------------------ the car
  const car = carModel(v);
  scene.add(car.root);
  const ghost = ghostModel(v);
  scene.add(ghost);
  const marks = tyreMarks(v);
  scene.add(marks.mesh);
  window.addEventListener("singletrack-frame", () => marks.add(S.telemetry, S.inputs));

  // ------------------------------------------------------------ cameras
  const driverCam = new THREE.PerspectiveCamera(62, 1, 0.05, GROUND_RADIUS_M * 1.5);
  const head = v.head_position_m;
  driverCam.position.set(head[0], head[1], head[2]); // from the CoG, in the body
  // look along the body's +x with +z up: the camera's own -z forward, +y up
  driverCam.quaternion.setFromRotationMatrix(new THREE.Matrix4().makeBasis(
    new THREE.Vector3(0, -1, 0), new THREE.Vector3(0, 0, 1), new THREE.Vector3(-1, 0, 0)));
  driverCam.rotateX(-0.06); // eyes a little down the road
  car.body.add(driverCam);
  const chaseCam = new THREE.PerspectiveCamera(60, 1, 0.1, GROUND_RADIUS_M * 1.5);
  chaseCam.up.set(0, 0, 1);
  const topCam = new THREE.OrthographicCamera(-1, 1, 1, -1, 0.1, 500);
  const cams = { driver: driverCam, chase: chaseCam, top: topCam };

  const state = { lastDraw: null, camera: "chase", zoom: 11.0, camHeading: null, lastT: null, spinF: 0, spinR: 0, w: 0, h: 0 };
  const times = [];

  function resize() {
    const dpr = window.devicePixelRatio || 1, W = canvas.clientWidth, H = canvas.clientHeight;
    if (W === state.w && H === state.h) return;
    state.w = W; state.h = H;
    renderer.setPixelRatio(dpr);
    renderer.setSize(W, H, false);
    driverCam.aspect = chaseCam.aspect = W / Math.max(1, H);
    driverCam.updateProjectionMatrix(); chaseCam.updateProjectionMatrix();
  }

  function pose(t) {
    if (t) return { x: t.x_m, y: t.y_m, z: t.z_m || 0, h: (t.heading_deg * Math.PI) / 180 };
    return { x: tr.start.x_m, y: tr.start.y_m, z: 0, h: (tr.start.heading_deg * Math.PI) / 180 };
  }

  function update(t, u, sess) {
    const p = pose(t);
    car.root.position.set(p.x, p.y, p.z);
    car.root.rotation.set(0, 0, p.h);
    // ISO: roll right side down + is +x rotation, pitch nose down + is +y rotation (z up)
    const roll = t ? ((t.roll_deg || 0) * Math.PI) / 180 : 0, pitch = t ? ((t.pitch_deg || 0) * Math.PI) / 180 : 0;
    car.body.rotation.set(roll, pitch, 0, "YXZ");
    const steer = t ? (t.steer_deg * Math.PI) / 180 : 0;
    car.steerL.rotation.z = car.steerR.rotation.z = steer;
    if (t) {
      const dt = state.lastT === null ? 0 : Math.max(0, Math.min(0.1, t.time_s - state.lastT));
      state.lastT = t.time_s;
      const wf = "wheel_speed_front_rpm" in t ? t.wheel_speed_front_rpm : t.wheel_speed_rpm;
      const wr = "wheel_speed_rear_rpm" in t ? t.wheel_speed_rear_rpm : t.wheel_speed_rpm;
      state.spinF = (state.spinF + (wf * Math.PI / 30) * dt) % (2 * Math.PI);
      state.spinR = (state.spinR + (wr * Math.PI / 30) * dt) % (2 * Math.PI);
    }
    const kF = t ? slipOf(t, "f") : 0, kR = t ? slipOf(t, "r") + (u && u.handbrake > 0.5 ? 1 : 0) : 0;
    for (const m of car.tyresF) m.color.setRGB(...tyreRGB(kF), THREE.SRGBColorSpace);
    for (const m of car.tyresR) m.color.setRGB(...tyreRGB(kR), THREE.SRGBColorSpace);
    const sp = t ? Math.hypot(t.vx_mps, t.vy_mps) : 0;
    car.arrow.visible = state.camera === "top" && sp > 0.3;
    if (car.arrow.visible) {
      car.arrow.setDirection(new THREE.Vector3(t.vx_mps / sp, t.vy_mps / sp, 0));
      car.arrow.setLength(Math.min(6, 0.25 * sp), 0.5, 0.3);
    }
    for (const m of car.spinF) m.rotation.y = state.spinF;
    for (const m of car.spinR) m.rotation.y = state.spinR;
    const lock = v.max_road_wheel_angle_deg * v.steering_ratio; // steering-wheel angle at full lock [deg]
    car.wheel.rotation.z = u ? (u.steering_wheel * lock * Math.PI) / 180 : 0; // + = left = counter-clockwise
    if (cones) {
      const hit = new Set((sess && sess.cones_hit) || []);
      for (let i = 0; i < cones.count; i++) cones.setColorAt(i, hit.has(i) ? CONE_HIT : CONE);
      cones.instanceColor.needsUpdate = true;
    }
    const g = sess && sess.ghost;
    ghost.visible = Array.isArray(g) && g.length === 3 && g.every(Number.isFinite);
    if (ghost.visible) { ghost.position.set(g[0], g[1], p.z); ghost.rotation.set(0, 0, g[2]); }
    car.exterior.visible = state.camera !== "driver";
    car.cockpit.visible = state.camera === "driver";
    sky.position.set(p.x, p.y, 0);
    ground.position.set(p.x, p.y, -0.02);
    sun.target.position.set(p.x, p.y, 0);
    sun.position.set(p.x + 30, p.y + 20, 100);
    if (state.camHeading === null) state.camHeading = p.h;
    let dh = p.h - state.camHeading;
    dh = Math.atan2(Math.sin(dh), Math.cos(dh));
    // the chase and top cameras follow the heading with a lag (a slide shows), the same at any frame rate
    const now = performance.now(), lagDt = state.lastDraw === null ? 0 : Math.min(1, (now - state.lastDraw) / 1000);
    state.lastDraw = now;
    state.camHeading += (1 - Math.exp(-lagDt / CAMERA_LAG_S)) * dh;
    const c = Math.cos(state.camHeading), s = Math.sin(state.camHeading);
    chaseCam.position.set(p.x - 6.5 * c, p.y - 6.5 * s, p.z + 2.4);
    chaseCam.lookAt(p.x + 4 * c, p.y + 4 * s, p.z + 0.6);
    // top: the car 62 % down the view, zoom px per metre as the old map
    const W = state.w, H = state.h, z = state.zoom;
    topCam.left = -W / 2 / z; topCam.right = W / 2 / z; topCam.top = H / 2 / z; topCam.bottom = -H / 2 / z;
    topCam.updateProjectionMatrix();
    const ahead = (0.12 * H) / z;
    topCam.position.set(p.x + ahead * c, p.y + ahead * s, p.z + 200);
    topCam.up.set(c, s, 0);
    topCam.lookAt(p.x + ahead * c, p.y + ahead * s, p.z);
  }

  function draw(t, u, sess) {
    resize();
    update(t, u, sess);
    const t0 = performance.now();
    renderer.render(scene, cams[state.camera]);
    if (state.finish) renderer.getContext().finish(); // the GPU's part too (for the benchmark)
    times.push(performance.now() - t0);
    if (times.length > FRAME_TIMES) times.shift();
  }

  function frameTimes() {
    const xs = [...times].sort((a, b) => a - b), q = (f) => (xs.length ? xs[Math.min(xs.length - 1, Math.floor(f * xs.length))] : NaN);
    return { n: xs.length, p50_ms: q(0.5), p95_ms: q(0.95), max_ms: xs.length ? xs[xs.length - 1] : NaN };
  }

  // One frame with the given camera and values, read back as a cols x rows grid of RGB (row 0 at the top).
  function probe(t, u, sess, camera, cols, rows) {
    const keep = state.camera;
    state.camera = camera;
    draw(t, u, sess);
    const gl = renderer.getContext(), w = gl.drawingBufferWidth, h = gl.drawingBufferHeight;
    const px = new Uint8Array(w * h * 4);
    gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, px);
    state.camera = keep;
    const out = [];
    for (let j = 0; j < rows; j++) {
      const y = h - 1 - Math.floor(((j + 0.5) * h) / rows);
      for (let i = 0; i < cols; i++) {
        const k = (y * w + Math.floor(((i + 0.5) * w) / cols)) * 4;
        out.push(px[k], px[k + 1], px[k + 2]);
      }
    }
    return { cols, rows, width: w, height: h, rgb: out };
  }

  return {
    cameras: CAMERAS,
    get camera() { return state.camera; },
    get lastFrameMs() { return times.length ? times[times.length - 1] : null; },
    set camera(name) { if (CAMERAS.includes(name)) state.camera = name; },
    next() { state.camera = CAMERAS[(CAMERAS.indexOf(state.camera) + 1) % CAMERAS.length]; return state.camera; },
    get zoom() { return state.zoom; },
    set zoom(z) { state.zoom = Math.max(0.5, Math.min(60, z)); },
    reset() { state.lastT = null; state.camHeading = null; marks.clear(); },
    get tyreMarks() { return marks.count(); },
    set finish(on) { state.finish = !!on; times.length = 0; },
    draw, probe, frameTimes, renderer,
  };
}

// How hard an axle slides: slip angle against 8 deg, slip ratio against 0.15 (1 = the tyre is past its peak).
function slipOf(t, axle) {
  const alpha = Math.abs(axle === "f" ? t.alpha_front_deg : t.alpha_rear_deg) / 8;
  const n = axle === "f" ? "slip_ratio_front" : "slip_ratio_rear";
  return Math.max(alpha, n in t ? Math.abs(t[n]) / 0.15 : 0);
}
function tyreRGB(slip) { // black to red, as the map always drew them
  const k = Math.min(1, slip);
  return [(30 + 200 * k) / 255, (30 + 20 * (1 - k)) / 255, 30 / 255];
}

// Tyre marks: a ring of quads on the ground, one per frame and wheel where the wheel slides.
function tyreMarks(v) {
  const MAX = 6000, pos = new Float32Array(MAX * 4 * 3), idx = new Uint32Array(MAX * 6);
  for (let q = 0; q < MAX; q++) idx.set([4 * q, 4 * q + 1, 4 * q + 2, 4 * q + 2, 4 * q + 1, 4 * q + 3], 6 * q);
  const g = new THREE.BufferGeometry();
  g.setAttribute("position", new THREE.BufferAttribute(pos, 3).setUsage(THREE.DynamicDrawUsage));
  g.setIndex(new THREE.BufferAttribute(idx, 1));
  g.setDrawRange(0, 0);
  const mesh = new THREE.Mesh(g, new THREE.MeshBasicMaterial({ color: 0x141414, transparent: true, opacity: 0.45,
    depthWrite: false, side: THREE.DoubleSide, polygonOffset: true, polygonOffsetFactor: -4, polygonOffsetUnits: -8 }));
  mesh.frustumCulled = false;
  let n = 0;
  const last = {};
  const a = v.cg_to_front_axle_m, b = v.wheelbase_m - a;
  const wheels = { fl: [a, v.track_front_m / 2], fr: [a, -v.track_front_m / 2], rl: [-b, v.track_rear_m / 2], rr: [-b, -v.track_rear_m / 2] };
  function add(t, u) {
    if (Math.abs(t.vx_mps) < 0.5) return;
    const h = (t.heading_deg * Math.PI) / 180, c = Math.cos(h), s = Math.sin(h), z = (t.z_m || 0) + 0.02;
    for (const k in wheels) {
      const [lon, lat] = wheels[k], p = [t.x_m + lon * c - lat * s, t.y_m + lon * s + lat * c];
      const slip = slipOf(t, k[0]) + (k[0] === "r" && u && u.handbrake > 0.5 ? 1 : 0), q = last[k];
      const d = q ? Math.hypot(p[0] - q[0], p[1] - q[1]) : 0;
      if (slip > 0.75 && q && d > 0.25 && d < 3) {
        const nx = (-(p[1] - q[1]) / d) * 0.11, ny = ((p[0] - q[0]) / d) * 0.11, o = (n % MAX) * 12;
        pos.set([q[0] + nx, q[1] + ny, z, q[0] - nx, q[1] - ny, z, p[0] + nx, p[1] + ny, z, p[0] - nx, p[1] - ny, z], o);
        n++;
        g.attributes.position.needsUpdate = true;
        g.setDrawRange(0, Math.min(n, MAX) * 6);
      }
      if (!q || d > 0.25 || slip <= 0.75) last[k] = p;
    }
  }
  function clear() { n = 0; g.setDrawRange(0, 0); for (const k in last) delete last[k]; }
  return { mesh, add, clear, count: () => Math.min(n, MAX) };
}

// A software rasteriser (SwiftShader in a headless browser, a machine without a GPU): no multisampling.
function softwareGL() {
  try {
    const gl = document.createElement("canvas").getContext("webgl2");
    const ext = gl && gl.getExtension("WEBGL_debug_renderer_info");
    const name = ext ? String(gl.getParameter(ext.UNMASKED_RENDERER_WEBGL)) : "";
    if (gl) { const lose = gl.getExtension("WEBGL_lose_context"); if (lose) lose.loseContext(); }
    return /swiftshader|llvmpipe|software/i.test(name);
  } catch (e) {
    return false;
  }
}

// ------------------------------------------------------------------ geometry builders
function skyDome() {
  const g = new THREE.SphereGeometry(GROUND_RADIUS_M * 1.2, 32, 16);
  g.rotateX(Math.PI / 2); // poles on z
  const pos = g.attributes.position, col = [], top = new THREE.Color(0x3f7fc8), hor = new THREE.Color(0xcfe3f2);
  for (let i = 0; i < pos.count; i++) {
    const e = Math.max(0, pos.getZ(i) / (GROUND_RADIUS_M * 1.2));
    const c = hor.clone().lerp(top, Math.pow(e, 0.6));
    col.push(c.r, c.g, c.b);
  }
  g.setAttribute("color", new THREE.Float32BufferAttribute(col, 3));
  const m = new THREE.Mesh(g, new THREE.MeshBasicMaterial({ vertexColors: true, side: THREE.BackSide, depthWrite: false }));
  m.renderOrder = -1;
  return m;
}

// Left normals, arc lengths and curvature of the centre line (closed or not), heights if the track has them.
function centreLine(tr) {
  const P = tr.centre_line_m, n = P.length, closed = tr.closed;
  const zs = Array.isArray(tr.elevation_m) && tr.elevation_m.length === n ? tr.elevation_m : null;
  const pts = [];
  let s = 0;
  for (let i = 0; i < n; i++) {
    const prev = P[closed ? (i - 1 + n) % n : Math.max(0, i - 1)], next = P[closed ? (i + 1) % n : Math.min(n - 1, i + 1)];
    let tx = next[0] - prev[0], ty = next[1] - prev[1];
    const L = Math.hypot(tx, ty) || 1;
    tx /= L; ty /= L;
    if (i > 0) s += Math.hypot(P[i][0] - P[i - 1][0], P[i][1] - P[i - 1][1]);
    pts.push({ x: P[i][0], y: P[i][1], z: zs ? zs[i] : 0, nx: -ty, ny: tx, s, k: 0 });
  }
  for (let i = 0; i < n; i++) {
    if (!closed && (i === 0 || i === n - 1)) continue;
    const a = pts[(i - 1 + n) % n], b = pts[i], c = pts[(i + 1) % n];
    const h1 = Math.atan2(b.y - a.y, b.x - a.x), h2 = Math.atan2(c.y - b.y, c.x - b.x);
    const d = Math.atan2(Math.sin(h2 - h1), Math.cos(h2 - h1));
    b.k = d / (0.5 * (Math.hypot(b.x - a.x, b.y - a.y) + Math.hypot(c.x - b.x, c.y - b.y)) || 1);
  }
  return pts;
}

// A strip between lateral offsets lo..hi [m] along the centre line from index i0 to i1 (wrapping), at height dz.
function strip(pos, col, idx, pts, i0, i1, lo, hi, dz, colour) {
  const n = pts.length, base = pos.length / 3;
  let m = 0;
  for (let j = i0; j <= i1; j++, m++) {
    const p = pts[j % n], c = typeof colour === "function" ? colour(p, j) : colour;
    pos.push(p.x + p.nx * lo, p.y + p.ny * lo, p.z + dz, p.x + p.nx * hi, p.y + p.ny * hi, p.z + dz);
    col.push(c.r, c.g, c.b, c.r, c.g, c.b);
  }
  for (let q = 0; q < m - 1; q++) {
    const a = base + 2 * q;
    idx.push(a, a + 2, a + 1, a + 1, a + 2, a + 3);
  }
}

function meshOf(pos, col, idx, basic, lift) {
  const g = new THREE.BufferGeometry();
  g.setAttribute("position", new THREE.Float32BufferAttribute(pos, 3));
  g.setAttribute("color", new THREE.Float32BufferAttribute(col, 3));
  g.setIndex(idx);
  g.computeVertexNormals();
  // drawn over what lies under them at any distance (no z-fighting far down the road)
  const opts = { vertexColors: true, side: THREE.DoubleSide, polygonOffset: true, polygonOffsetFactor: -lift, polygonOffsetUnits: -2 * lift };
  return new THREE.Mesh(g, basic ? new THREE.MeshBasicMaterial(opts) : new THREE.MeshLambertMaterial(opts));
}

function trackGeometry(tr) {
  const pts = centreLine(tr), n = pts.length, last = tr.closed ? n : n - 1, hw = tr.width_m / 2;
  const asphalt = new THREE.Color(0x55595e), white = new THREE.Color(0xeeeeee), red = new THREE.Color(0xc62828);
  let pos = [], col = [], idx = [];
  strip(pos, col, idx, pts, 0, last, -hw, hw, 0.0, asphalt);
  const road = meshOf(pos, col, idx, false, 1);
  pos = []; col = []; idx = [];
  strip(pos, col, idx, pts, 0, last, hw - 0.35, hw - 0.2, 0.01, white); // edge lines
  strip(pos, col, idx, pts, 0, last, -hw + 0.2, -hw + 0.35, 0.01, white);
  for (let j = 0; j < last; j++) { // centre dashes: on where the arc length is in the first part of a period
    const s = pts[j].s % (DASH_ON_M + DASH_OFF_M);
    if (s < DASH_ON_M) strip(pos, col, idx, pts, j, j + 1, -0.06, 0.06, 0.01, white);
  }
  const marks = meshOf(pos, col, idx, true, 3);
  pos = []; col = []; idx = [];
  const block = (p) => (Math.floor(p.s / KERB_BLOCK_M) % 2 ? white : red);
  let j = 0;
  while (j < last) { // runs of corner points, a point of margin either side
    if (Math.abs(pts[j].k) < KERB_CURVATURE) { j++; continue; }
    let e = j;
    while (e + 1 < last && Math.abs(pts[e + 1].k) >= KERB_CURVATURE) e++;
    const a = Math.max(0, j - 1), b = Math.min(tr.closed ? n : n - 1, e + 1);
    strip(pos, col, idx, pts, a, b, hw, hw + KERB_WIDTH_M, 0.03, block);
    strip(pos, col, idx, pts, a, b, -hw - KERB_WIDTH_M, -hw, 0.03, block);
    j = e + 1;
  }
  const kerbs = meshOf(pos, col, idx, false, 2);
  const st = tr.start, sh = (st.heading_deg * Math.PI) / 180;
  const start = new THREE.Mesh(new THREE.PlaneGeometry(0.5, tr.width_m), new THREE.MeshBasicMaterial({ color: 0xffffff }));
  start.position.set(st.x_m, st.y_m, 0.015);
  start.rotation.z = sh;
  return { road, marks, kerbs, start, points: pts };
}

function coneMesh(tr) {
  const cs = tr.cones_m || [];
  if (!cs.length) return null;
  const g = new THREE.ConeGeometry(0.16, 0.5, 12);
  g.rotateX(Math.PI / 2);
  g.translate(0, 0, 0.25);
  const m = new THREE.InstancedMesh(g, new THREE.MeshLambertMaterial({ color: 0xffffff }), cs.length);
  const mat = new THREE.Matrix4();
  cs.forEach((c, i) => { mat.makeTranslation(c[0], c[1], 0); m.setMatrixAt(i, mat); m.setColorAt(i, new THREE.Color(0xff8f00)); });
  return m;
}

function surfaceMeshes(tr) {
  const list = Array.isArray(tr.surfaces) ? tr.surfaces : [];
  if (!list.length) return null;
  const group = new THREE.Group();
  list.forEach((sf, i) => {
    if (!Array.isArray(sf.polygon) || sf.polygon.length < 3) return;
    const shape = new THREE.Shape(sf.polygon.map((p) => new THREE.Vector2(p[0], p[1])));
    const m = new THREE.Mesh(new THREE.ShapeGeometry(shape), new THREE.MeshLambertMaterial({
      color: SURFACE_RGB[sf.kind] || 0x888888, transparent: true, opacity: sf.kind === "wet" ? 0.55 : 0.85, depthWrite: false }));
    m.position.z = 0.02 + 0.001 * i;
    group.add(m);
  });
  return group;
}

// The car: root at the ground under the CoG, yawed; body pitched and rolled about the CoG; wheels on the body.
function carModel(v) {
  const a = v.cg_to_front_axle_m, b = v.wheelbase_m - a, tw = Math.max(v.track_front_m, v.track_rear_m);
  const front = a + v.front_overhang_m, rear = b + v.rear_overhang_m, w = tw + 0.3, hg = v.cg_height_m, r = v.wheel_radius_m;
  const root = new THREE.Group(), body = new THREE.Group(), exterior = new THREE.Group(), cockpit = new THREE.Group();
  body.position.z = hg;
  root.add(body);
  body.add(exterior, cockpit);
  const paint = new THREE.MeshLambertMaterial({ color: BODY_RGB });
  const glass = new THREE.MeshLambertMaterial({ color: 0x203040 });
  const box = (lx, ly, lz, x, y, z, mat, parent) => {
    const m = new THREE.Mesh(new THREE.BoxGeometry(lx, ly, lz), mat);
    m.position.set(x, y, z - hg);
    parent.add(m);
    return m;
  };
  const wheelTop = 2 * r + 0.02;
  box(front + rear, w, 1.0 - wheelTop, (front - rear) / 2, 0, (1.0 + wheelTop) / 2, paint, exterior); // above the wheels
  box(front + rear, tw - 0.4, wheelTop - 0.22, (front - rear) / 2, 0, (wheelTop + 0.22) / 2, paint, exterior); // sills
  box(2.1, w - 0.2, 0.5, -0.35, 0, 1.0 + 0.25, glass, exterior); // glasshouse
  box(1.7, w - 0.3, 0.04, -0.4, 0, 1.51, paint, exterior); // roof
  // what the driver sees: the bonnet, the dashboard, the steering wheel
  const eye = hg + v.head_position_m[2];
  const bonnet = box(front - 0.9, w, 0.05, 0.9 + (front - 0.9) / 2, 0, eye - 0.39, paint, cockpit);
  bonnet.rotation.y = 0.14; // sloping down to the nose
  box(0.45, w - 0.1, 0.14, 0.7, 0, eye - 0.42, new THREE.MeshLambertMaterial({ color: 0x222428 }), cockpit);
  const head = v.head_position_m;
  const wheelMount = new THREE.Group();
  wheelMount.position.set(head[0] + 0.55, head[1], head[2] - 0.4);
  wheelMount.rotation.y = -1.15; // the column leans back toward the driver
  cockpit.add(wheelMount);
  const wheel = new THREE.Group();
  wheelMount.add(wheel);
  const grip = new THREE.MeshLambertMaterial({ color: 0x111111 });
  const rim = new THREE.Mesh(new THREE.TorusGeometry(0.185, 0.018, 8, 40), grip);
  wheel.add(rim);
  for (const ang of [Math.PI / 2, -Math.PI / 2, Math.PI]) { // 9, 3 and 6 o'clock
    const spoke = new THREE.Mesh(new THREE.BoxGeometry(0.18, 0.03, 0.015), grip);
    spoke.position.set(0.09 * Math.cos(ang), 0.09 * Math.sin(ang), 0);
    spoke.rotation.z = ang;
    wheel.add(spoke);
  }
  const mark = new THREE.Mesh(new THREE.BoxGeometry(0.03, 0.04, 0.02), new THREE.MeshBasicMaterial({ color: 0xffc107 }));
  mark.position.set(0.185, 0, 0); // the 12 o'clock mark (the wheel's local +x points up the rim)
  wheel.add(mark);
  wheel.rotation.order = "XYZ";
  // wheels: steer about z, spin about the axle (y); a light spoke makes the spin visible
  const tyreGeo = new THREE.CylinderGeometry(r, r, 0.22, 20);
  const hub = new THREE.MeshLambertMaterial({ color: 0xcfd8dc });
  const spinF = [], spinR = [], tyresF = [], tyresR = [];
  const mkWheel = (x, y, steered) => {
    const tyre = new THREE.MeshLambertMaterial({ color: 0x1e1e1e }); // its own: coloured by its axle's slip
    (steered ? tyresF : tyresR).push(tyre);
    const steer = new THREE.Group();
    steer.position.set(x, y, r - hg);
    const spin = new THREE.Group();
    spin.add(new THREE.Mesh(tyreGeo, tyre));
    const bar = new THREE.Mesh(new THREE.BoxGeometry(r * 1.6, 0.235, 0.09), hub);
    spin.add(bar);
    steer.add(spin);
    exterior.add(steer);
    (steered ? spinF : spinR).push(spin);
    return steer;
  };
  const steerL = mkWheel(a, v.track_front_m / 2, true), steerR = mkWheel(a, -v.track_front_m / 2, true);
  mkWheel(-b, v.track_rear_m / 2, false); mkWheel(-b, -v.track_rear_m / 2, false);
  // the velocity of the CoG, drawn over the roof (the top-down view): its angle to the body is the slip angle
  const arrow = new THREE.ArrowHelper(new THREE.Vector3(1, 0, 0), new THREE.Vector3(0, 0, 1.7), 1, 0xffeb3b, 0.5, 0.3);
  root.add(arrow);
  return { root, body, exterior, cockpit, wheel, steerL, steerR, spinF, spinR, tyresF, tyresR, arrow };
}

function ghostModel(v) {
  const a = v.cg_to_front_axle_m, b = v.wheelbase_m - a, w = Math.max(v.track_front_m, v.track_rear_m) + 0.3;
  const front = a + v.front_overhang_m, rear = b + v.rear_overhang_m;
  const m = new THREE.Mesh(new THREE.BoxGeometry(front + rear, w, 1.3),
    new THREE.MeshLambertMaterial({ color: 0xffffff, transparent: true, opacity: 0.35, depthWrite: false }));
  m.geometry.translate((front - rear) / 2, 0, 0.3 + 0.65);
  m.visible = false;
  return m;
}

// ------------------------------------------------------------------ start once the page has its config
function start() {
  const canvas = document.getElementById("world");
  try {
    S.view3d = makeView(canvas, S.config);
  } catch (e) {
    S.view3dError = String(e && e.message ? e.message : e);
    const note = document.getElementById("no-webgl");
    if (note) { note.textContent = "No 3D view: " + S.view3dError; note.classList.remove("hidden"); }
  }
}
if (S.config) start(); else window.addEventListener("singletrack-config", start, { once: true });

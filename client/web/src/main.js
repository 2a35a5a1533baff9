// The browser review client (docs/architecture.md §11): connects to the
// ssdfd that served it over /ws, shows the shaded distance image with the
// legend, navigates (orbit: drag; pan: shift/right drag; dolly: wheel; fly:
// WASD/QE), supersedes requests while moving and refines at rest, reads out
// the pixel under the cursor, pins measurements, lists clearance pairs of the
// view and of the whole model, writes BCF and keeps the view in the URL
// fragment (#cam=...&k=grid&D=1&thr=50&s=128&g=0; a token may come as
// &token=..., it is never written back into links).
import { Connection, OUT, encodeRender, encodeSceneInfoRequest, encodeClearance } from './wire.js';
import { lambertFactors, applyFactors } from './shade.js';
import { buildBcf } from './bcf.js';

const $ = (id) => document.getElementById(id);
const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
const add = (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
const mul = (a, s) => [a[0] * s, a[1] * s, a[2] * s];
const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const norm = (a) => mul(a, 1 / Math.hypot(a[0], a[1], a[2]));
const len = (a) => Math.hypot(a[0], a[1], a[2]);

const state = {
  conn: null, scene: null, names: new Map(), camera: null, hidden: new Set(), query: new Set(), env: new Set(),
  frame: null, generation: 0, shownGeneration: 0, inFlight: new Map(), refinements: 0, lastChange: 0,
  pins: [], rows: [], sort: { key: 'distance_m', dir: 1 }, modelRows: null,
};
window.ssdf = state;  // for the browser tests and the console

function settings() {
  return {
    kernel: $('kernel').value, radius_m: Number($('radius').value), threshold_m: Number($('threshold').value) / 1000,
    samples: Number($('samples').value), guard_px: Number($('guard').value),
  };
}

// ---- URL fragment ------------------------------------------------------------
function readFragment() {
  const p = new URLSearchParams(location.hash.slice(1));
  const out = { token: p.get('token') || '' };
  if (p.get('cam')) {
    const v = p.get('cam').split(',').map(Number);
    if (v.length >= 6 && v.every(Number.isFinite)) out.cam = v;
  }
  for (const [k, id] of [['k', 'kernel'], ['D', 'radius'], ['thr', 'threshold'], ['s', 'samples'], ['g', 'guard']])
    if (p.get(k) !== null) $(id).value = p.get(k);
  return out;
}

function viewLink() {
  const c = state.camera, s = settings();
  const f = (x) => Number(x.toFixed(4));
  const cam = [...c.position, ...c.target, c.fov_y_deg].map(f).join(',');
  const p = new URLSearchParams({ cam, k: s.kernel, D: s.radius_m, thr: s.threshold_m * 1000, s: s.samples, g: s.guard_px });
  return `${location.origin}${location.pathname}#${p.toString()}`;
}

// ---- requests ------------------------------------------------------------------
function request(refine) {
  const s = settings();
  const all = state.scene.objects.map((o) => o.id);
  const visibleIds = all.filter((id) => !state.hidden.has(id));
  // Hidden objects still occlude (the protocol renders every object) but get no
  // distances and are no one's nearest object.
  const query = state.query.size ? [...state.query].filter((id) => !state.hidden.has(id)) : state.hidden.size ? visibleIds : [];
  const env = state.env.size ? [...state.env].filter((id) => !state.hidden.has(id)) : state.hidden.size ? visibleIds : [];
  return {
    camera: state.camera, kernel: s.kernel === 'directed-cone' ? 'directed' : s.kernel,
    directed_cone: s.kernel === 'directed-cone', samples: s.samples, radius_m: s.radius_m,
    threshold_m: s.threshold_m, guard_px: s.guard_px, query_set: query, environment_set: env,
    outputs: OUT.distance | OUT.nearest | OUT.color | OUT.visible | OUT.depth | OUT.witness,
    // Not progressive: a frame drawn before its chunks arrived would seed the
    // refinement with holes; the supersede rule bounds the lag instead.
    refine, progressive: false,
  };
}

function submit(refine) {
  const gen = state.generation;
  const t0 = performance.now();
  const req = request(refine);
  const cam = structuredClone(req.camera);  // the camera this answer is for (state.camera moves on)
  const p = state.conn.request((id) => encodeRender(id, req));
  state.inFlight.set(p.id, gen);
  p.then((m) => show(m, gen, t0, cam), (e) => {
    if (e.codeName !== 'Superseded') status(`render: ${e.message}`, true);
  }).finally(() => state.inFlight.delete(p.id));
}

function changed() {
  state.generation++;
  state.refinements = 0;
  state.lastChange = performance.now();
  history.replaceState(null, '', viewLink());
  $('link').href = viewLink();
  // At most two in flight: the server supersedes the queued one, so lag
  // never builds up while moving.
  if (state.inFlight.size < 2) submit(false);
  else state.pendingChange = true;
  drawOverlay();
}

function tick() {
  const now = performance.now();
  if (state.conn && state.camera) {
    if (state.pendingChange && state.inFlight.size < 2) {
      state.pendingChange = false;
      submit(false);
    } else if (state.inFlight.size === 0 && state.shownGeneration === state.generation &&
               state.refinements < Number($('refine').value) && now - state.lastChange > 300) {
      state.refinements++;
      submit(true);
    }
    move((now - (state.lastTick || now)) / 1000);
  }
  state.lastTick = now;
  requestAnimationFrame(tick);
}

async function show(m, gen, t0, cam) {
  if (gen < state.shownGeneration) return;  // an older camera's answer arrived late
  // Phase times for bench/web_latency.py (window.ssdf.lastMarks).
  const marks = { start: performance.now() };
  state.lastMarks = marks;  // an answer dropped below leaves its later marks unset
  // The browser decodes the PNG off the main thread; the shading factors
  // (which need the depth only) are computed meanwhile.
  const decoding = createImageBitmap(new Blob([m.png], { type: 'image/png' }));
  const shadeCam = { ...cam, width: m.width, height: m.height };
  const factors = m.depth ? lambertFactors(m.depth, shadeCam) : null;
  marks.factors = performance.now();
  const bitmap = await decoding;
  marks.bitmap = performance.now();
  if (gen < state.shownGeneration) return;  // a newer answer was shown while this one decoded
  const canvas = $('image');
  canvas.width = bitmap.width;
  canvas.height = bitmap.height;
  const ctx = canvas.getContext('2d', { willReadFrequently: true });
  ctx.drawImage(bitmap, 0, 0);
  if (factors && m.width === bitmap.width) {
    const img = ctx.getImageData(0, 0, m.width, m.height);
    applyFactors(img.data, factors);
    ctx.putImageData(img, 0, 0);
  }
  bitmap.close();
  marks.shaded = performance.now();
  $('overlay').width = canvas.width;
  $('overlay').height = canvas.height;
  state.frame = { ...m, camera: { ...cam, width: m.width, height: m.height }, generation: gen };
  state.shownGeneration = Math.max(state.shownGeneration, gen);
  const ms = performance.now() - t0;
  state.lastFrameMs = ms;
  $('indicator').textContent = `${ms.toFixed(0)} ms (server ${m.renderMs.toFixed(0)} ms) · ` +
    `${m.complete ? 'complete' : 'incomplete'} · ${m.refined ? `refined ×${m.frames}` : 'first frame'}`;
  $('indicator').className = m.complete ? '' : 'incomplete';
  document.body.dataset.frames = String((Number(document.body.dataset.frames) || 0) + 1);
  viewPairs();
  drawOverlay();
  marks.end = performance.now();
}

// One render of the current view, timed from the request to the shaded image
// on screen: the canvas updated and the next frame drawn (bench/web_latency.py
// compares it with ssdf-client render). Also the phases, in ms from the
// request: the answer's arrival and decode, the shading factors, the PNG
// decoded, the canvas shaded, the rest of show() (read-outs, view pairs).
state.timedRender = async () => {
  const t0 = performance.now();
  const req = request(false);
  const m = await state.conn.request((id) => encodeRender(id, req));
  await show(m, state.generation, t0, structuredClone(req.camera));
  const shown = performance.now();
  // requestAnimationFrame runs before the next frame is drawn; the task
  // after it runs once that frame (with the new canvas) has been produced.
  await new Promise((resolve) => requestAnimationFrame(() => setTimeout(resolve, 0)));
  const rel = (x) => x - t0;
  const mk = state.lastMarks;
  return {
    ms: rel(performance.now()), shown_ms: rel(shown), server_ms: m.renderMs, queue_ms: m.queueMs,
    phases: { received: rel(m.receivedAt), decoded: rel(m.decodedAt), factors: rel(mk.factors), png: rel(mk.bitmap),
      shaded: rel(mk.shaded), show_end: rel(mk.end) },
  };
};

// ---- camera --------------------------------------------------------------------
function basis(c) {
  const f = norm(sub(c.target, c.position));
  const r = norm(cross(f, c.up));
  return { f, r, u: cross(r, f) };
}

function orbit(dx, dy) {
  const c = state.camera;
  const off = sub(c.position, c.target);
  const { r } = basis(c);
  const rot = (v, axis, a) => {  // Rodrigues
    const k = norm(axis), cos = Math.cos(a), sin = Math.sin(a);
    return add(add(mul(v, cos), mul(cross(k, v), sin)), mul(k, dot(k, v) * (1 - cos)));
  };
  let o = rot(off, [0, 1, 0], -dx * 0.008);
  const o2 = rot(o, r, -dy * 0.008);
  if (Math.abs(dot(norm(o2), [0, 1, 0])) < 0.98) o = o2;  // not over the pole
  c.position = add(c.target, o);
  changed();
}

function pan(dx, dy) {
  const c = state.camera;
  const { r, u } = basis(c);
  const s = (len(sub(c.target, c.position)) * 2 * Math.tan((c.fov_y_deg * Math.PI) / 360)) / c.height;
  const d = add(mul(r, -dx * s), mul(u, dy * s));
  c.position = add(c.position, d);
  c.target = add(c.target, d);
  changed();
}

function dolly(steps) {
  const c = state.camera;
  const off = sub(c.position, c.target);
  c.position = add(c.target, mul(off, Math.pow(1.1, steps)));
  changed();
}

const keys = new Set();
function move(dt) {
  if (!keys.size || dt <= 0) return;
  const c = state.camera;
  const { f, r } = basis(c);
  const speed = Math.max(0.2, len(sub(c.target, c.position)) * 0.5) * dt;
  let d = [0, 0, 0];
  if (keys.has('w')) d = add(d, f);
  if (keys.has('s')) d = sub(d, f);
  if (keys.has('d')) d = add(d, r);
  if (keys.has('a')) d = sub(d, r);
  if (keys.has('e')) d = add(d, [0, 1, 0]);
  if (keys.has('q')) d = sub(d, [0, 1, 0]);
  if (len(d) === 0) return;
  d = mul(norm(d), speed);
  c.position = add(c.position, d);
  c.target = add(c.target, d);
  changed();
}

// Looks at a world point from the current direction, `dist` away.
function lookAt(point, dist) {
  const c = state.camera;
  const { f } = basis(c);
  c.target = point.slice();
  c.position = sub(point, mul(f, dist));
  changed();
}

// World point -> canvas pixel of the shown frame's camera (null behind it).
function project(p, cam) {
  const { f, r, u } = basis(cam);
  const v = sub(p, cam.position);
  const z = dot(v, f);
  if (z <= cam.near) return null;
  const t = Math.tan((cam.fov_y_deg * Math.PI) / 360);
  const x = dot(v, r) / (z * t * (cam.width / cam.height));
  const y = dot(v, u) / (z * t);
  return [((x + 1) / 2) * cam.width, ((1 - y) / 2) * cam.height];
}

// ---- read-outs -------------------------------------------------------------------
const nameOf = (id) => (id ? state.names.get(id)?.name || `#${id}` : '—');
const mm = (d) => (Number.isFinite(d) ? `${(d * 1000).toFixed(1)} mm` : Number.isNaN(d) ? 'no surface' : 'clear (≥ D)');

function pixelInfo(x, y) {
  const m = state.frame;
  if (!m || x < 0 || y < 0 || x >= m.width || y >= m.height) return null;
  const i = y * m.width + x;
  const cam = m.camera;
  const { f, r, u } = basis(cam);
  const t = Math.tan((cam.fov_y_deg * Math.PI) / 360);
  const ndx = ((x + 0.5) / m.width) * 2 - 1, ndy = 1 - ((y + 0.5) / m.height) * 2;
  const z = m.depth ? m.depth[i] : NaN;
  const point = Number.isFinite(z)
    ? add(cam.position, add(mul(f, z), add(mul(r, ndx * t * (m.width / m.height) * z), mul(u, ndy * t * z))))
    : null;
  const w = m.witness ? [m.witness[3 * i], m.witness[3 * i + 1], m.witness[3 * i + 2]] : null;
  return {
    x, y, distance: m.distance ? m.distance[i] : NaN, visible: m.visible ? m.visible[i] : 0,
    nearest: m.nearest ? m.nearest[i] : 0, point, witness: w && w.every(Number.isFinite) ? w : null,
  };
}

function describe(p) {
  const fmt = (v) => (v ? v.map((c) => c.toFixed(3)).join(', ') : '—');
  return `d ${mm(p.distance)} · ${nameOf(p.visible)} → ${nameOf(p.nearest)} · witness ${fmt(p.witness)}`;
}

function canvasPixel(ev) {
  const c = $('image');
  const rect = c.getBoundingClientRect();
  return [Math.floor(((ev.clientX - rect.left) * c.width) / rect.width),
    Math.floor(((ev.clientY - rect.top) * c.height) / rect.height)];
}

function drawOverlay() {
  const o = $('overlay');
  const ctx = o.getContext('2d');
  ctx.clearRect(0, 0, o.width, o.height);
  if (!state.frame) return;
  const cam = { ...state.camera, width: state.frame.width, height: state.frame.height };
  ctx.lineWidth = 2;
  for (const p of state.pins) {
    if (!p.point || !p.witness) continue;
    const a = project(p.point, cam), b = project(p.witness, cam);
    if (!a || !b) continue;
    ctx.strokeStyle = '#ffff00';
    ctx.beginPath();
    ctx.moveTo(a[0], a[1]);
    ctx.lineTo(b[0], b[1]);
    ctx.stroke();
    ctx.fillStyle = '#ffffff';
    ctx.fillRect(a[0] - 2, a[1] - 2, 5, 5);
    ctx.fillStyle = '#00ffff';
    ctx.fillRect(b[0] - 2, b[1] - 2, 5, 5);
  }
}

function renderPins() {
  const ul = $('pins');
  ul.replaceChildren(...state.pins.map((p, k) => {
    const li = document.createElement('li');
    li.textContent = `${k + 1}: ${describe(p)}`;
    return li;
  }));
}

// ---- clearance -------------------------------------------------------------------
// The view's pairs: {A(x), n(x)} with d(x) under the threshold, closest pixel each
// (docs/architecture.md §10 "the same truth per view").
function viewPairs() {
  const m = state.frame;
  const thr = settings().threshold_m;
  if (state.modelRows || !m || !m.distance || !m.visible || !(thr > 0)) {
    if (!state.modelRows) setRows([]);
    return;
  }
  const best = new Map();
  for (let i = 0; i < m.width * m.height; ++i) {
    const d = m.distance[i];
    if (!(d < thr) || !m.visible[i] || !m.nearest[i]) continue;
    const a = Math.min(m.visible[i], m.nearest[i]), b = Math.max(m.visible[i], m.nearest[i]);
    const key = a * 4294967296 + b;
    const cur = best.get(key);
    if (!cur || d < cur.distance_m) best.set(key, { a, b, distance_m: d, pixel: i });
  }
  const rows = [];
  for (const r of best.values()) {
    const p = pixelInfo(r.pixel % m.width, Math.floor(r.pixel / m.width));
    rows.push({ ...r, witness_a: p.point || [0, 0, 0], witness_b: p.witness || p.point || [0, 0, 0], kind: 'clearance', source: 'view' });
  }
  setRows(rows);
}

function setRows(rows) {
  state.rows = rows;
  const { key, dir } = state.sort;
  const val = (r) => (key === 'a' ? nameOf(r.a) : key === 'b' ? nameOf(r.b) : r[key]);
  rows.sort((x, y) => (val(x) < val(y) ? -dir : val(x) > val(y) ? dir : 0));
  const body = $('pairs').tBodies[0];
  body.replaceChildren(...rows.map((r) => {
    const tr = document.createElement('tr');
    for (const v of [nameOf(r.a), nameOf(r.b), (r.distance_m * 1000).toFixed(1), r.kind]) {
      const td = document.createElement('td');
      td.textContent = v;
      tr.appendChild(td);
    }
    tr.onclick = () => {
      const mid = mul(add(r.witness_a, r.witness_b), 0.5);
      lookAt(mid, Math.max(0.5, 2 * settings().radius_m, 20 * r.distance_m));
    };
    return tr;
  }));
  $('pair-count').textContent = `${rows.length} pairs (${state.modelRows ? 'model-wide' : 'this view'})`;
}

async function modelWide() {
  const thr = settings().threshold_m;
  if (!(thr > 0)) return status('clearance: set a threshold first', true);
  $('model').disabled = true;
  try {
    const r = await state.conn.request((id) => encodeClearance(id, { threshold_m: thr }),
      (p) => { $('pair-count').textContent = `analysing: ${p.done}/${p.total} chunk pairs, ${p.found} pairs`; });
    state.modelRows = r.pairs.map((p) => ({ ...p, source: 'model' }));
    setRows(state.modelRows);
  } catch (e) {
    status(`clearance: ${e.message}`, true);
  } finally {
    $('model').disabled = false;
  }
}

function downloadBcf() {
  const rows = state.rows;
  const names = (id) => state.names.get(id) || { name: `#${id}`, source_id: '' };
  const camera = (r) => {
    const mid = mul(add(r.witness_a, r.witness_b), 0.5);
    const { f } = basis(state.camera);
    return { position: sub(mid, mul(f, Math.max(0.5, 20 * r.distance_m))), target: mid, up: [0, 1, 0], fov_y_deg: state.camera.fov_y_deg };
  };
  // No snapshot: one picture of the current view would be wrong for every
  // other topic; the viewpoint's camera shows each pair.
  const zip = buildBcf(rows, names, camera, null);
  const a = document.createElement('a');
  a.href = URL.createObjectURL(new Blob([zip], { type: 'application/zip' }));
  a.download = 'clearance.bcfzip';
  state.lastBcf = zip;
  a.click();
}

// ---- objects ---------------------------------------------------------------------
function renderObjects() {
  const filter = $('search').value.toLowerCase();
  const ul = $('objects');
  const items = state.scene.objects.filter((o) => !filter || o.name.toLowerCase().includes(filter) || String(o.id) === filter);
  ul.replaceChildren(...items.slice(0, 500).map((o) => {
    const li = document.createElement('li');
    const box = (set, title) => {
      const c = document.createElement('input');
      c.type = 'checkbox';
      c.title = title;
      c.checked = set.has(o.id);
      c.onchange = () => { if (c.checked) set.add(o.id); else set.delete(o.id); changed(); };
      return c;
    };
    const label = document.createElement('span');
    label.textContent = ` ${o.id} ${o.name}`;
    li.append(box(state.query, 'query set'), box(state.env, 'environment set'), box(state.hidden, 'hide'), label);
    return li;
  }));
}

function isolate() {  // the searched objects alone are measured
  const filter = $('search').value.toLowerCase();
  state.query = new Set(state.scene.objects.filter((o) => o.name.toLowerCase().includes(filter)).map((o) => o.id));
  renderObjects();
  changed();
}

// ---- start -----------------------------------------------------------------------
function status(text, bad = false) {
  $('status').textContent = text;
  $('status').className = bad ? 'bad' : '';
}

async function connect() {
  const frag = readFragment();
  const token = $('token').value || frag.token;
  const url = `${location.protocol === 'https:' ? 'wss' : 'ws'}://${location.host}/ws`;
  const conn = new Connection(url);
  conn.onclose = (e) => status(e.message, true);
  try {
    const w = await conn.open(token);
    state.conn = conn;
    status(`connected to ${w.server} (protocol ${w.version})`);
  } catch (e) {
    status(`connect: ${e.message}`, true);
    return;
  }
  state.scene = await conn.request((id) => encodeSceneInfoRequest(id));
  for (const o of state.scene.objects) state.names.set(o.id, o);
  const c = state.scene.default_camera || {
    position: [5, 5, 5], target: [0, 0, 0], up: [0, 1, 0], fov_y_deg: 60, near: 0.05, far: 1000, width: 400, height: 400,
  };
  state.camera = { ...c, width: Number($('width').value) || c.width, height: Number($('height').value) || c.height };
  if (frag.cam) {
    state.camera.position = frag.cam.slice(0, 3);
    state.camera.target = frag.cam.slice(3, 6);
    if (frag.cam[6] > 0 && frag.cam[6] < 180) state.camera.fov_y_deg = frag.cam[6];
  }
  $('scene').textContent = `${state.scene.objects.length} objects, ${state.scene.triangles} triangles; camera: ${state.scene.default_camera_source || 'none'}`;
  renderObjects();
  changed();
}

function wire() {
  const img = $('view');
  let drag = null;
  img.addEventListener('mousedown', (ev) => { drag = { x: ev.clientX, y: ev.clientY, pan: ev.shiftKey || ev.button === 2, moved: false }; ev.preventDefault(); });
  window.addEventListener('mouseup', (ev) => {
    if (drag && !drag.moved && state.frame) {  // a click pins the read-out
      const [x, y] = canvasPixel(ev);
      const p = pixelInfo(x, y);
      if (p && p.point) { state.pins.push(p); renderPins(); drawOverlay(); }
    }
    drag = null;
  });
  window.addEventListener('mousemove', (ev) => {
    if (drag && state.camera) {
      const dx = ev.clientX - drag.x, dy = ev.clientY - drag.y;
      if (Math.abs(dx) + Math.abs(dy) >= 2) {
        drag.moved = true;
        drag.x = ev.clientX;
        drag.y = ev.clientY;
        if (drag.pan) pan(dx, dy); else orbit(dx, dy);
      }
    }
  });
  img.addEventListener('contextmenu', (ev) => ev.preventDefault());
  img.addEventListener('wheel', (ev) => { if (state.camera) { dolly(Math.sign(ev.deltaY)); ev.preventDefault(); } }, { passive: false });
  $('image').addEventListener('mousemove', (ev) => {
    const [x, y] = canvasPixel(ev);
    const p = pixelInfo(x, y);
    $('hover').textContent = p ? describe(p) : '';
    state.hover = p;
  });
  window.addEventListener('keydown', (ev) => {
    if (ev.target.tagName === 'INPUT' || ev.target.tagName === 'SELECT') return;
    const k = ev.key.toLowerCase();
    if ('wasdqe'.includes(k) && k.length === 1) keys.add(k);
  });
  window.addEventListener('keyup', (ev) => keys.delete(ev.key.toLowerCase()));
  for (const id of ['kernel', 'radius', 'threshold', 'samples', 'guard']) $(id).addEventListener('change', () => {
    state.modelRows = null;
    changed();
  });
  $('search').addEventListener('input', renderObjects);
  $('isolate').onclick = isolate;
  $('show-all').onclick = () => { state.query.clear(); state.env.clear(); state.hidden.clear(); renderObjects(); changed(); };
  $('model').onclick = modelWide;
  $('view-pairs').onclick = () => { state.modelRows = null; viewPairs(); };
  $('bcf').onclick = downloadBcf;
  $('clear-pins').onclick = () => { state.pins = []; renderPins(); drawOverlay(); };
  $('connect').onclick = connect;
  for (const th of $('pairs').tHead.rows[0].cells) th.onclick = () => {
    const key = th.dataset.key;
    state.sort = { key, dir: state.sort.key === key ? -state.sort.dir : 1 };
    setRows(state.rows);
  };
  window.addEventListener('hashchange', () => {
    const f = readFragment();
    if (f.cam && state.camera) {
      state.camera.position = f.cam.slice(0, 3);
      state.camera.target = f.cam.slice(3, 6);
      changed();
    }
  });
}

wire();
requestAnimationFrame(tick);
connect();

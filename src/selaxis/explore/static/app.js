// selaxis explorer: the page. Every number it shows comes from the server (the library); this file
// only draws the scene geometry it is sent and keeps the state (melted axes, forces, frozen steps).
// Units: mm, N; angles in degrees (as on the CLI).
import * as THREE from './vendor/three.module.min.js';

const $ = (id) => document.getElementById(id);
const FORCE_MAX = 30;          // slider range, N
const TIP_FRAME = 10;          // tip frame axis length, mm
// Gravity choices, m/s^2 in the base frame (the CLI's --gravity GX,GY,GZ).
const GRAVITY = { none: null, '-z': [0, 0, -9.81], '+z': [0, 0, 9.81], '-y': [0, -9.81, 0] };
const MAX_SAMPLES = 20000;     // the server's bound on Monte Carlo samples
const PHYSICS = { gravity: 'none', contact: true, uncertainty: false, samples: 200, memory: 'reference', convex: 'wrap' };
const CONVEX = ['wrap', 'arc', 'chord'];   // the convex-side span models (the CLI's --convex)

const state = {
  element: 'default', info: null,
  steps: [],                   // frozen steps: [{axes, forces}]
  axes: [], forces: [],        // the step being edited
  plan: null, planJob: null, cloudJob: null,
  physics: { ...PHYSICS },     // gravity choice, self-contact, uncertainty (samples), memory, convex
};
window.selaxis = { state, timings: [], renders: 0, idle: false };

// ------------------------------------------------------------------ server calls
async function api(path, body, method) {
  const opts = { method: method || (body === undefined ? 'GET' : 'POST') };
  if (body !== undefined) {
    opts.headers = { 'Content-Type': 'application/json' };
    opts.body = JSON.stringify(body);
  }
  const response = await fetch(path, opts);
  const type = response.headers.get('Content-Type') || '';
  if (!type.startsWith('application/json')) {
    if (!response.ok) throw new Error(response.statusText);
    return response.blob();
  }
  const data = await response.json();
  if (!response.ok) throw new Error(data.error || response.statusText);
  data._serverMs = parseFloat((response.headers.get('Server-Timing') || '').split('dur=')[1]);
  return data;
}

function status(text, isError) {
  $('status').textContent = text;
  $('status').className = isError ? 'error' : '';
}

// ------------------------------------------------------------------ the 3-D view
const view = $('view');
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio || 1);
view.appendChild(renderer.domElement);
const scene = new THREE.Scene();
scene.background = new THREE.Color('#ffffff');
const camera = new THREE.PerspectiveCamera(35, 1, 1, 5000);
camera.up.set(0, 0, 1);        // z up, as in the figures
const strip = new THREE.Group();
const cloud = new THREE.Group();
const band = new THREE.Group();   // the ±1 sigma tip ellipsoid of the uncertainty
scene.add(strip, cloud, band);
const orbit = { target: new THREE.Vector3(30, 0, 0), radius: 150, azimuth: -Math.PI / 3, elevation: 0.6 };

function placeCamera() {
  const o = orbit, c = Math.cos(o.elevation);
  camera.position.set(
    o.target.x + o.radius * c * Math.cos(o.azimuth),
    o.target.y + o.radius * c * Math.sin(o.azimuth),
    o.target.z + o.radius * Math.sin(o.elevation));
  camera.lookAt(o.target);
}

function resize() {
  const w = view.clientWidth, h = view.clientHeight;
  renderer.setSize(w, h);
  camera.aspect = w / Math.max(h, 1);
  camera.updateProjectionMatrix();
  draw();
}

function draw() { placeCamera(); renderer.render(scene, camera); }

// Materials are made once per kind and colour and kept: a new material costs a program set-up
// in the renderer on every shape (most of the draw time under a software WebGL).
const materials = new Map();
function material(kind, params) {
  const key = kind + JSON.stringify(params);
  if (!materials.has(key)) materials.set(key, new THREE[kind](params));
  return materials.get(key);
}

function disposeAll(group) {
  group.traverse((o) => { if (o.geometry) o.geometry.dispose(); });
  group.clear();
}

function facesMesh(faces) {
  // Every face is a convex polygon (a plate cut along straight fold lines, or a hinge quad): a fan.
  const pos = [], col = [], edges = [];
  const c = new THREE.Color();
  for (const f of faces) {
    c.set(f.color);
    const p = f.points;
    for (let k = 1; k + 1 < p.length; k++) {
      for (const q of [p[0], p[k], p[k + 1]]) { pos.push(...q); col.push(c.r, c.g, c.b); }
    }
    if (f.edged) for (let k = 0; k < p.length; k++) edges.push(...p[k], ...p[(k + 1) % p.length]);
  }
  const g = new THREE.BufferGeometry();
  g.setAttribute('position', new THREE.Float32BufferAttribute(pos, 3));
  g.setAttribute('color', new THREE.Float32BufferAttribute(col, 3));
  const mesh = new THREE.Mesh(g, material('MeshBasicMaterial', {
    vertexColors: true, side: THREE.DoubleSide, polygonOffset: true, polygonOffsetFactor: 1, polygonOffsetUnits: 1,
  }));
  const eg = new THREE.BufferGeometry();
  eg.setAttribute('position', new THREE.Float32BufferAttribute(edges, 3));
  const lines = new THREE.LineSegments(eg, material('LineBasicMaterial', { color: '#404040' }));
  return [mesh, lines];
}

function tube(points, radius, color) {
  const path = new THREE.CurvePath();
  for (let k = 0; k + 1 < points.length; k++) {
    path.add(new THREE.LineCurve3(new THREE.Vector3(...points[k]), new THREE.Vector3(...points[k + 1])));
  }
  const g = new THREE.TubeGeometry(path, Math.max(2, 2 * (points.length - 1)), radius, 6, false);
  return new THREE.Mesh(g, material('MeshBasicMaterial', { color, depthTest: false }));
}

function polyline(points, material) {
  const g = new THREE.BufferGeometry().setFromPoints(points.map((p) => new THREE.Vector3(...p)));
  const line = new THREE.Line(g, material);
  if (material.isLineDashedMaterial) line.computeLineDistances();
  return line;
}

function frameScene(sc) {
  // Look at the strip's bounding box from the figures' default direction, far enough to hold it.
  const box = new THREE.Box3();
  for (const f of sc.faces) for (const p of f.points) box.expandByPoint(new THREE.Vector3(...p));
  box.getCenter(orbit.target);
  const size = box.getSize(new THREE.Vector3()).length();
  orbit.radius = 0.52 * size / Math.tan((camera.fov * Math.PI) / 360);
  state.needFrame = false;
}

function ghostMesh(faces) {
  // The frozen shape before this step, faded grey (as the figures draw it): no depth writes, so
  // the strip in front of or behind it stays whole.
  const pos = [];
  for (const p of faces) for (let k = 1; k + 1 < p.length; k++) pos.push(...p[0], ...p[k], ...p[k + 1]);
  const g = new THREE.BufferGeometry();
  g.setAttribute('position', new THREE.Float32BufferAttribute(pos, 3));
  return new THREE.Mesh(g, material('MeshBasicMaterial', {
    color: '#bdbdbd', transparent: true, opacity: 0.25, depthWrite: false, side: THREE.DoubleSide,
  }));
}

function drawScene(sc, previous) {
  const tStart = performance.now();
  if (state.needFrame) frameScene(sc);
  disposeAll(strip);
  strip.add(...facesMesh(sc.faces));
  if (previous) strip.add(ghostMesh(previous));
  // Lattice lines and tendons drawn over the plates (as the figures do): they lie inside the strip.
  for (const piece of sc.lattice) {
    const color = piece.melted ? sc.colors.melted : sc.colors.lattice;
    const line = polyline(piece.points, material('LineBasicMaterial', { color, depthTest: false }));
    line.renderOrder = 2;
    line.userData = { segment: piece.segment, axis: piece.axis };
    strip.add(line);
    if (piece.melted) { const t = tube(piece.points, 0.35, color); t.renderOrder = 2; strip.add(t); }
  }
  for (const t of sc.tendons) {
    const obj = t.pulled
      ? tube(t.points, 0.45, t.color)
      : polyline(t.points, material('LineDashedMaterial', { color: t.color, dashSize: 1.5, gapSize: 1.0, depthTest: false }));
    obj.renderOrder = 3;
    strip.add(obj);
  }
  const T = sc.tip, p = new THREE.Vector3(T[0][3], T[1][3], T[2][3]);
  // Tip frame x, y, z: pure red, green, blue (the melted lines' red stays distinct).
  ['#ff0000', '#00a000', '#0000ff'].forEach((color, k) => {
    const e = new THREE.Vector3(T[0][k], T[1][k], T[2][k]).multiplyScalar(TIP_FRAME).add(p);
    const line = polyline([p.toArray(), e.toArray()], material('LineBasicMaterial', { color, depthTest: false }));
    line.renderOrder = 4;
    strip.add(line);
  });
  const tBuilt = performance.now();
  draw();
  window.selaxis.lastDraw = { build: tBuilt - tStart, render: performance.now() - tBuilt };
}

// Orbit (drag), zoom (wheel), pick (click without dragging).
const raycaster = new THREE.Raycaster();
raycaster.params.Line.threshold = 1.0;   // mm
raycaster.params.Points.threshold = 1.0;
let drag = null;
view.addEventListener('pointerdown', (e) => {
  drag = { x: e.clientX, y: e.clientY, moved: 0 };
  view.setPointerCapture(e.pointerId);
});
view.addEventListener('pointermove', (e) => {
  if (!drag) { view.classList.toggle('pick', !!pickAt(e)); return; }
  const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
  drag.moved += Math.abs(dx) + Math.abs(dy);
  drag.x = e.clientX; drag.y = e.clientY;
  orbit.azimuth -= 0.01 * dx;
  orbit.elevation = Math.max(-1.5, Math.min(1.5, orbit.elevation + 0.01 * dy));
  draw();
});
view.addEventListener('pointerup', (e) => {
  const click = drag && drag.moved < 4;
  drag = null;
  if (click) onClick(e);
});
view.addEventListener('wheel', (e) => {
  e.preventDefault();
  orbit.radius = Math.max(10, Math.min(2000, orbit.radius * Math.exp(0.001 * e.deltaY)));
  draw();
}, { passive: false });

function pickAt(e) {
  const r = renderer.domElement.getBoundingClientRect();
  const ndc = new THREE.Vector2(((e.clientX - r.left) / r.width) * 2 - 1, -((e.clientY - r.top) / r.height) * 2 + 1);
  raycaster.setFromCamera(ndc, camera);
  const lattice = strip.children.filter((o) => o.isLine && o.userData.segment);
  const hit = raycaster.intersectObjects(lattice, false)[0];
  if (hit) return { line: hit.object.userData };
  const point = raycaster.intersectObjects(cloud.children, false)[0];
  // The cloud's own tip (hit.point is the nearest point on the ray, within the pick radius).
  return point ? { point: new THREE.Vector3().fromBufferAttribute(point.object.geometry.attributes.position, point.index) } : null;
}

function onClick(e) {
  const pick = pickAt(e);
  if (!pick) return;
  if (pick.line) {
    const { segment, axis } = pick.line;
    state.axes[segment - 1] = state.axes[segment - 1] === axis ? 0 : axis;
    syncControls();
    update(performance.now());
  } else {
    $('target').value = pick.point.toArray().map((v) => v.toFixed(2)).join(',');
  }
}

// ------------------------------------------------------------------ controls
function axisName(segment, axis) {
  return axis === 0 ? 'solid' : state.info.candidates[segment][axis - 1].name || `axis ${axis}`;
}

function buildControls() {
  const info = state.info;
  $('element-name').textContent = info.name ? `· ${info.name}` : '';
  const seg = $('segments'); seg.innerHTML = '';
  for (let i = 0; i < info.n_segments; i++) {
    const row = document.createElement('label'); row.className = 'segment';
    const sel = document.createElement('select'); sel.id = `axis-${i + 1}`;
    for (let j = 0; j <= info.candidates[i].length; j++) sel.add(new Option(`${j}: ${axisName(i, j)}`, j));
    sel.addEventListener('change', () => { state.axes[i] = Number(sel.value); update(performance.now()); });
    row.append(`segment ${i + 1}`, sel);
    seg.append(row);
  }
  const forces = $('forces'); forces.innerHTML = '';
  info.tendons.forEach((t, k) => {
    const row = document.createElement('div'); row.className = 'force';
    const slider = Object.assign(document.createElement('input'), { type: 'range', id: `force-${k + 1}`, min: 0, max: FORCE_MAX, step: 0.05 });
    const box = Object.assign(document.createElement('input'), { type: 'number', id: `force-${k + 1}-value`, min: 0, step: 0.01 });
    slider.title = box.title = `${t.name}: tension in N`;
    slider.addEventListener('input', () => { state.forces[k] = Number(slider.value); box.value = slider.value; update(performance.now()); });
    box.addEventListener('input', () => {
      const v = Number(box.value);
      if (box.value === '' || !Number.isFinite(v) || v < 0) { status(`${t.name}: a tension is a number >= 0 N`, true); return; }
      state.forces[k] = v; slider.value = v; update(performance.now());
    });
    row.append(t.name, slider, box);
    forces.append(row);
  });
}

function syncControls() {
  state.axes.forEach((a, i) => { $(`axis-${i + 1}`).value = a; });
  // The control being typed in keeps its text (writing "4" back over "4." would stop the typing).
  const set = (el, v) => { if (el !== document.activeElement) el.value = v; };
  state.forces.forEach((f, k) => { set($(`force-${k + 1}`), f); set($(`force-${k + 1}-value`), f); });
  const ol = $('steps'); ol.innerHTML = '';
  for (const st of state.steps) {
    const li = document.createElement('li');
    li.textContent = `axes ${st.axes.join(' ')}  forces ${st.forces.map(fmtForce).join(' ')} N (frozen)`;
    ol.append(li);
  }
  const li = document.createElement('li');
  li.textContent = `axes ${state.axes.join(' ')}  forces ${state.forces.map(fmtForce).join(' ')} N (now)`;
  ol.append(li);
}

function physicsControls() {
  const p = state.physics;
  $('gravity').value = p.gravity; $('self-contact').checked = p.contact;
  $('uncertainty').checked = p.uncertainty; $('samples').value = p.samples; $('memory').value = p.memory;
  $('convex').value = p.convex;
}

// The physics fields of a request (the server's defaults are left out: weightless, with
// self-contact).
function physicsBody(withMemory) {
  const p = state.physics, out = {};
  if (GRAVITY[p.gravity]) out.gravity = GRAVITY[p.gravity];
  if (!p.contact) out.self_contact = false;
  if (withMemory) out.memory = p.memory;
  if (p.convex !== PHYSICS.convex) out.convex = p.convex;
  return out;
}

$('gravity').addEventListener('change', () => { state.physics.gravity = $('gravity').value; update(performance.now()); });
$('self-contact').addEventListener('change', () => { state.physics.contact = $('self-contact').checked; update(performance.now()); });
$('uncertainty').addEventListener('change', () => { state.physics.uncertainty = $('uncertainty').checked; update(performance.now()); });
$('memory').addEventListener('change', () => { state.physics.memory = $('memory').value; update(performance.now()); });
$('convex').addEventListener('change', () => { state.physics.convex = $('convex').value; update(performance.now()); });
$('samples').addEventListener('change', () => {
  const v = Number($('samples').value);
  if (!Number.isInteger(v) || v < 1 || v > MAX_SAMPLES) {
    status(`samples: give a whole number in 1 .. ${MAX_SAMPLES}`, true);
    $('samples').value = state.physics.samples;
    return;
  }
  state.physics.samples = v; update(performance.now());
});

const fmtForce = (f) => String(Math.round(f * 1000) / 1000);
const fmt = (values, digits = 3) => values.map((v) => v.toFixed(digits)).join(', ');

// ------------------------------------------------------------------ the URL holds the state
// kind: 'axes' (whole numbers >= 0), 'forces' (numbers >= 0, N) or 'position' (any numbers, mm).
function parseList(text, n, kind, what) {
  const parts = text.split(',').map((v) => (v.trim() === '' ? NaN : Number(v)));
  const bad = (v) => !Number.isFinite(v) || (kind === 'axes' && !Number.isInteger(v)) || (kind !== 'position' && v < 0);
  if (parts.length !== n || parts.some(bad)) {
    const wanted = { axes: 'axis indices', forces: 'tensions >= 0 (N)', position: 'coordinates (mm)' }[kind];
    throw new Error(`${what}: give ${n} ${wanted}, got "${text}"`);
  }
  return parts;
}

function checkAxes(axes, what) {
  axes.forEach((a, i) => {
    const n = state.info.candidates[i].length;
    if (a > n) throw new Error(`${what}: segment ${i + 1} has no axis ${a}; allowed 0 (solid) to ${n}`);
  });
  return axes;
}

function readUrl() {
  const q = new URLSearchParams(location.search), info = state.info;
  state.axes = new Array(info.n_segments).fill(0);
  state.forces = new Array(info.n_tendons).fill(0);
  state.steps = [];
  try {
    if (q.get('axes')) state.axes = checkAxes(parseList(q.get('axes'), info.n_segments, 'axes', 'axes'), 'axes');
    if (q.get('forces')) state.forces = parseList(q.get('forces'), info.n_tendons, 'forces', 'forces');
    const g = q.get('gravity');
    if (g !== null) {
      if (!(g in GRAVITY)) throw new Error(`gravity: one of ${Object.keys(GRAVITY).join(', ')}, got "${g}"`);
      state.physics.gravity = g;
    }
    const m = q.get('memory');
    if (m !== null) {
      if (m !== 'reference' && m !== 'cast') throw new Error(`memory: reference or cast, got "${m}"`);
      state.physics.memory = m;
    }
    const cv = q.get('convex');
    if (cv !== null) {
      if (!CONVEX.includes(cv)) throw new Error(`convex: one of ${CONVEX.join(', ')}, got "${cv}"`);
      state.physics.convex = cv;
    }
    const c = q.get('contact');
    if (c !== null) {
      if (c !== '0' && c !== '1') throw new Error(`contact: 0 or 1, got "${c}"`);
      state.physics.contact = c === '1';
    }
    const u = q.get('uncertainty');
    if (u !== null) {
      const n = Number(u);
      if (u.trim() === '' || !Number.isInteger(n) || n < 0 || n > MAX_SAMPLES) {
        throw new Error(`uncertainty: the number of samples, 1 .. ${MAX_SAMPLES} (0: off), got "${u}"`);
      }
      state.physics.uncertainty = n > 0;
      if (n > 0) state.physics.samples = n;
    }
    if (q.get('steps')) {
      state.steps = q.get('steps').split(';').map((s) => {
        const [a, f] = s.split(':');
        return { axes: checkAxes(parseList(a || '', info.n_segments, 'axes', 'steps'), 'steps'), forces: parseList(f || '', info.n_tendons, 'forces', 'steps') };
      });
    }
  } catch (err) {
    // A bad address shows the flat strip and says why, rather than half of what was asked.
    status(`address: ${err.message}`, true); state.keepError = true;
    state.axes.fill(0); state.forces.fill(0); state.steps = []; state.physics = { ...PHYSICS };
  }
}

function writeUrl() {
  const q = new URLSearchParams();
  if (state.element !== 'default') q.set('element', state.element);
  if (state.steps.length) q.set('steps', state.steps.map((s) => `${s.axes.join(',')}:${s.forces.map(fmtForce).join(',')}`).join(';'));
  q.set('axes', state.axes.join(','));
  q.set('forces', state.forces.map(fmtForce).join(','));
  const p = state.physics;
  if (p.gravity !== PHYSICS.gravity) q.set('gravity', p.gravity);
  if (p.contact !== PHYSICS.contact) q.set('contact', p.contact ? '1' : '0');
  if (p.memory !== PHYSICS.memory) q.set('memory', p.memory);
  if (p.convex !== PHYSICS.convex) q.set('convex', p.convex);
  if (p.uncertainty) q.set('uncertainty', String(p.samples));
  history.replaceState(null, '', `?${q.toString().replace(/%2C/g, ',').replace(/%3A/g, ':').replace(/%3B/g, ';')}`);
}

// ------------------------------------------------------------------ updating the shape
// One request in flight; while it runs, only the newest state waits (a drag never queues up).
let busy = false, waiting = null;

function update(t0) {
  window.selaxis.idle = false;
  invalidateSpread();
  waiting = { t0: waiting ? waiting.t0 : t0 };
  if (!busy) pump();
}

function allSteps() {
  return [...state.steps.map((s) => ({ axes: [...s.axes], forces: [...s.forces] })), { axes: [...state.axes], forces: [...state.forces] }];
}

async function pump() {
  busy = true;
  while (waiting) {
    const { t0 } = waiting; waiting = null;
    const steps = allSteps();
    try {
      const tSend = performance.now();
      const reply = steps.length === 1
        ? api('/api/forward', { element: state.element, ...steps[0], ...physicsBody(false), view: true })
        : api('/api/sequence', { element: state.element, steps, ...physicsBody(true), view: true });
      writeUrl(); syncControls();   // while the server works
      const res = await reply;
      const [eq, v, serverMs] = steps.length === 1 ? [res, res.view, res._serverMs] : [res.view.equilibrium, res.view, res._serverMs];
      const tReply = performance.now();
      showReadout(eq, v, res);
      drawScene(v.scene, v.previous);
      const tDrawn = performance.now();
      await new Promise((r) => requestAnimationFrame(() => r()));
      const tShown = performance.now();
      window.selaxis.renders += 1;
      window.selaxis.timings.push({
        total: tShown - t0, request: tReply - tSend, server: serverMs, draw: tShown - tReply, build: tDrawn - tReply,
      });
      if (state.keepError) state.keepError = false;   // an error in the address stays for the first shape
      else status(`${steps.length} step(s), shown in ${(tShown - t0).toFixed(0)} ms`, false);
    } catch (err) {
      status(err.message, true);
    }
  }
  busy = false;
  window.selaxis.idle = true;   // every change so far is drawn
  document.body.dataset.renders = window.selaxis.renders;
  if (state.physics.uncertainty) refreshSpread();
}

// ------------------------------------------------------------------ the uncertainty spread
// Monte Carlo over the stiffness stds takes from a fraction of a second to seconds, so it is a
// request of its own once the shape is shown (never in the drag loop); a newer change discards it.
let spreadGen = 0;

function invalidateSpread() {
  spreadGen += 1;
  disposeAll(band);
  const el = $('spread');
  delete el.dataset.thetaStd; delete el.dataset.tipStd;
  el.textContent = state.physics.uncertainty ? '…' : 'off';
}

async function refreshSpread() {
  const gen = spreadGen, steps = allSteps(), samples = state.physics.samples;
  $('spread').textContent = `computing (${samples} samples) …`;
  try {
    const res = steps.length === 1
      ? await api('/api/forward', { element: state.element, ...steps[0], ...physicsBody(false), uncertainty: { samples } })
      : await api('/api/sequence', { element: state.element, steps, ...physicsBody(true), uncertainty: { samples, tip: 'loaded' } });
    if (gen !== spreadGen) return;   // the state changed meanwhile
    showSpread(steps.length === 1 ? res : res.steps[res.steps.length - 1]);
  } catch (err) {
    if (gen !== spreadGen) return;
    $('spread').textContent = 'not computed';
    status(err.message, true);
  }
}

function showSpread(u) {
  const el = $('spread');
  el.textContent = `θ std ${fmt(u.theta_std_deg, 2)} deg; tip std ${fmt(u.tip_std_mm, 2)} mm`
    + ` (${u.uncertainty.samples} samples)`;
  el.dataset.thetaStd = JSON.stringify(u.theta_std_deg);
  el.dataset.tipStd = JSON.stringify(u.tip_std_mm);
  // The ±1 sigma band of the tip: an axis-aligned ellipsoid at the mean, radii the stds.
  disposeAll(band);
  const m = new THREE.Mesh(new THREE.SphereGeometry(1, 24, 16), material('MeshBasicMaterial', {
    color: '#7b3294', transparent: true, opacity: 0.3, depthWrite: false,
  }));
  m.scale.set(...u.tip_std_mm.map((s) => Math.max(s, 0.05)));
  m.position.set(...u.tip_mean_mm);
  m.renderOrder = 5;
  band.add(m);
  draw();
  window.selaxis.spreads = (window.selaxis.spreads || 0) + 1;
}

function jointList(flags) {
  return flags.map((f, i) => (f ? i + 1 : 0)).filter((i) => i > 0).join(', ');
}

function showReadout(eq, v, res) {
  const th = $('theta');
  th.textContent = fmt(eq.theta_deg);
  th.dataset.deg = JSON.stringify(eq.theta_deg);
  $('bend').textContent = fmt(v.bend_deg);
  $('bend').dataset.deg = JSON.stringify(v.bend_deg);
  const lim = $('limits');
  lim.innerHTML = '';
  eq.at_limit.forEach((at, i) => {
    const s = document.createElement('span');
    s.textContent = at ? `joint ${i + 1} at limit (${eq.limits_deg.upper[i].toFixed(1)}°)` : `${i + 1}: –`;
    if (at) s.className = 'limit';
    lim.append(s, ' ');
  });
  $('stability').textContent = `${eq.converged ? 'converged' : 'NOT converged'}, ${eq.stable ? 'stable' : 'UNSTABLE'} (${eq.method})`;
  $('tip').textContent = fmt(eq.tip.position);
  $('tip').dataset.mm = JSON.stringify(eq.tip.position);
  const c = v.check;
  const atLimit = eq.at_limit.some((a) => a);
  $('check').textContent = `forces back ${fmt(c.forces_nonneg)} N, residual ${c.residual.toExponential(1)} N·mm, `
    + (c.reachable ? 'reachable' : 'not reachable') + (atLimit ? ' (a joint at its limit carries part of the load)' : '')
    + (res.gravity_m_s2 || eq.self_contact ? '; the check is the weightless, contact-free model' : '');
  const physics = [
    res.gravity_m_s2 ? `gravity on (${res.gravity_m_s2.join(', ')}) m/s²` : 'gravity off',
    eq.self_contact === null ? 'self-contact off' : 'self-contact on',
  ];
  physics.push(res.memory ? `memory ${res.memory}` : `memory ${state.physics.memory} (acts from the second step)`);
  physics.push(`convex side ${res.convex}`);
  $('physics').textContent = physics.join(' · ');
  const contact = $('contact');
  contact.dataset.touching = JSON.stringify(eq.touching);
  contact.className = eq.self_contact ? 'limit' : '';
  contact.textContent = eq.touching === null ? 'not checked (self-contact off)'
    : eq.touching.length ? eq.touching.map(([a, b]) => `bodies ${a} and ${b} touch`).join(', ') : 'none';
  const warn = [];
  if (eq.chord_through_fold && eq.chord_through_fold.some((f) => f)) {
    warn.push(`chord through the fold at joint(s) ${jointList(eq.chord_through_fold)} (the chord model is unphysical there)`);
  }
  if (eq.solid_beyond_validity && eq.solid_beyond_validity.some((f) => f)) {
    warn.push(`solid joint(s) ${jointList(eq.solid_beyond_validity)} bent beyond the solid validity angle`);
  }
  $('warnings').textContent = warn.length ? warn.join('; ') : 'none';
  $('warnings').className = warn.length ? 'limit' : '';
}

// For tests and scripts: the screen position (CSS pixels in the view) of a point a fraction s
// along the longest drawn piece of lattice line (segment, axis), or null if none is drawn.
window.selaxis.screenOf = (segment, axis, s = 0.5) => {
  let best = null, bestLength = 0;
  for (const o of strip.children) {
    if (!o.isLine || o.userData.segment !== segment || o.userData.axis !== axis) continue;
    const p = o.geometry.attributes.position;
    const a = new THREE.Vector3().fromBufferAttribute(p, 0), b = new THREE.Vector3().fromBufferAttribute(p, p.count - 1);
    if (a.distanceTo(b) > bestLength) { bestLength = a.distanceTo(b); best = a.lerp(b, s); }
  }
  return best ? window.selaxis.project(best.toArray()) : null;
};
// The uncertainty band drawn: [{center, radii}] in mm (empty when none is shown).
window.selaxis.band = () => band.children.map((m) => ({ center: m.position.toArray(), radii: m.scale.toArray() }));
// The screen position (CSS pixels) of a point p = [x, y, z] in mm, base frame.
window.selaxis.project = (p) => {
  const ndc = new THREE.Vector3(...p).project(camera), r = renderer.domElement.getBoundingClientRect();
  return { x: r.left + ((ndc.x + 1) / 2) * r.width, y: r.top + ((1 - ndc.y) / 2) * r.height };
};

// ------------------------------------------------------------------ successive melting
$('cool').addEventListener('click', () => {
  state.steps.push({ axes: [...state.axes], forces: [...state.forces] });
  state.axes = state.axes.map(() => 0);
  state.forces = state.forces.map(() => 0);
  update(performance.now());
});

$('undo').addEventListener('click', () => {
  if (!state.steps.length) { state.axes = state.axes.map(() => 0); state.forces = state.forces.map(() => 0); }
  else { const last = state.steps.pop(); state.axes = last.axes; state.forces = last.forces; }
  update(performance.now());
});

function download(name, blob) {
  const a = Object.assign(document.createElement('a'), { href: URL.createObjectURL(blob), download: name });
  document.body.append(a); a.click(); a.remove();
  setTimeout(() => URL.revokeObjectURL(a.href), 10000);
}

function exportedSteps() {
  const steps = allSteps();
  const last = steps[steps.length - 1];
  // A last step with nothing melted and no force changes nothing: leave it out (unless alone).
  if (steps.length > 1 && last.axes.every((a) => a === 0) && last.forces.every((f) => f === 0)) steps.pop();
  return steps;
}

function sequenceToml() {
  const lines = ['# A successive-melting sequence from the selaxis explorer.', '# Run it with `selaxis sequence FILE`.'];
  if (state.element !== 'default') lines.push(`# element: ${state.info.name || state.element} (give it with --element FILE)`);
  const g = GRAVITY[state.physics.gravity];
  if (g) lines.push(`# shown with gravity: add --gravity ${g.join(',')}`);
  if (!state.physics.contact) lines.push('# shown without self-contact (the paper\'s model): add --no-self-contact');
  lines.push(`memory = "${state.physics.memory}"   # cooled joints' memory: "reference" or "cast"`);
  if (state.physics.convex !== PHYSICS.convex) lines.push(`convex = "${state.physics.convex}"   # convex-side span model`);
  for (const st of exportedSteps()) {
    lines.push('', '[[step]]', `axes = [${st.axes.join(', ')}]`, `forces = [${st.forces.map((f) => Number(f).toString()).join(', ')}]`);
  }
  return lines.join('\n') + '\n';
}

$('export-toml').addEventListener('click', () => download('sequence.toml', new Blob([sequenceToml()], { type: 'application/toml' })));
for (const format of ['png', 'svg']) {
  $(`export-${format}`).addEventListener('click', async () => {
    try {
      const blob = await api('/api/figure', { element: state.element, steps: exportedSteps(), ...physicsBody(true), format });
      download(`selaxis-figure.${format}`, blob);
    } catch (err) { status(err.message, true); }
  });
}
$('export-view').addEventListener('click', () => {
  draw();
  renderer.domElement.toBlob((blob) => download('selaxis-view.png', blob), 'image/png');
});

// ------------------------------------------------------------------ plan and workspace (jobs)
const jobs = {};   // the page's running job per kind: a new plan replaces the one still running
// A job's state is asked for at once, then after 25, 50, 100 and 200 ms, then every 250 ms: a
// short job's result shows as soon as it is ready, a long one is asked about four times a second.
const POLL_FIRST_MS = 25, POLL_MS = 250;
window.selaxis.pollWaits = [];   // the waits between one job's state requests, ms (for tests)

async function runJob(path, body, progressId, cancelId, onDone) {
  if (jobs[path]) await api(`/api/jobs/${jobs[path]}`, undefined, 'DELETE').catch(() => {});
  const job = await api(path, body);
  jobs[path] = job.job;
  const cancel = $(cancelId);
  cancel.disabled = false;
  cancel.onclick = () => api(`/api/jobs/${job.job}`, undefined, 'DELETE');
  const waits = window.selaxis.pollWaits = [];
  for (let wait = POLL_FIRST_MS; ; wait = Math.min(2 * wait, POLL_MS)) {
    const s = await api(`/api/jobs/${job.job}`);
    const done = s.total ? ` ${Math.round((100 * s.done) / s.total)} %` : '';
    $(progressId).textContent = `${s.kind} ${s.state}${done}, ${s.elapsed_s.toFixed(1)} s`;
    if (s.state !== 'running') {
      if (jobs[path] === job.job) delete jobs[path]; else return;   // replaced by a newer one
      cancel.disabled = true;
      if (s.state === 'done') onDone(s.result);
      if (s.error) status(s.error, true);
      return;
    }
    waits.push(wait);
    await new Promise((r) => setTimeout(r, wait));
  }
}

$('plan').addEventListener('click', async () => {
  try {
    const target = parseList($('target').value, 3, 'position', 'target');
    $('plan-result').innerHTML = ''; $('plan-apply').disabled = true;
    const body = { element: state.element, target, steps: Number($('plan-steps').value), ...physicsBody(false), convex: state.physics.convex };
    await runJob('/api/plan', body, 'plan-progress', 'plan-cancel', (plan) => {
      state.plan = plan;
      for (const st of plan.steps) {
        const li = document.createElement('li');
        li.textContent = `axes ${st.axes.join(' ')}  forces ${st.forces.map((f) => f.toFixed(3)).join(' ')} N`;
        $('plan-result').append(li);
      }
      const li = document.createElement('li');
      li.textContent = `tip ${fmt(plan.tip.position)} mm, ${plan.error_mm.toFixed(3)} mm away: ${plan.reachable ? 'reachable' : 'out of reach'}`;
      $('plan-result').append(li);
      $('plan-apply').disabled = plan.steps.length === 0;
    });
  } catch (err) { status(err.message, true); }
});

$('plan-apply').addEventListener('click', () => {
  const steps = state.plan.steps;
  state.steps = steps.slice(0, -1).map((s) => ({ axes: [...s.axes], forces: [...s.forces] }));
  state.axes = [...steps[steps.length - 1].axes];
  state.forces = [...steps[steps.length - 1].forces];
  update(performance.now());
});

$('workspace').addEventListener('click', async () => {
  try {
    await runJob('/api/workspace', { element: state.element, mode: 'selective', convex: state.physics.convex, ...(state.physics.contact ? {} : { self_contact: false }) }, 'workspace-progress', 'workspace-cancel', (ws) => {
      disposeAll(cloud);   // (its material is shared and kept)
      const g = new THREE.BufferGeometry().setFromPoints(ws.points.map((p) => new THREE.Vector3(...p)));
      cloud.add(new THREE.Points(g, material('PointsMaterial', { color: '#3182bd', size: 1.5, sizeAttenuation: true })));
      $('workspace-progress').textContent += ` · ${ws.n_configurations} tips, ${ws.figure_of_merit} voxels; click a point to take it as the target`;
      draw();
    });
  } catch (err) { status(err.message, true); }
});

// ------------------------------------------------------------------ element designs
$('element-file').addEventListener('change', async (e) => {
  const file = e.target.files[0];
  if (!file) return;
  try {
    const info = await api('/api/element', { toml: await file.text(), name: file.name });
    state.element = info.id; state.info = info;
    state.steps = []; state.axes = new Array(info.n_segments).fill(0); state.forces = new Array(info.n_tendons).fill(0);
    buildControls(); frame(); status(`loaded ${file.name}`, false);
    update(performance.now());
  } catch (err) { status(err.message, true); }
});

function frame() { state.needFrame = true; }

async function start() {
  const q = new URLSearchParams(location.search);
  state.element = q.get('element') || 'default';
  try {
    state.info = await api(`/api/element?element=${encodeURIComponent(state.element)}`);
  } catch (err) {
    status(err.message, true);
    state.element = 'default';
    state.info = await api('/api/element');
  }
  buildControls();
  readUrl();
  physicsControls();
  frame();
  window.addEventListener('resize', resize);
  resize();
  update(performance.now());
}

start();

// The viewer's start and its panels (docs/viewer.md). Everything the page knows comes from the
// server that served it: `info`, `sun`, `occupied`, `sunlit` and `plan` through POST /rpc, the
// buildings and the replay from /api/*. `window.helio` is the test hook (viewer/tests).
import * as THREE from 'three';
import { Rpc, tokenFromFragment } from './rpc.js';
import { SceneView, viewBoxFromThree } from './scene.js';
import { TileLoader } from './tiles.js';
import { GroundLayer, makeGrid, gridPoints, batch, shadowColor, sunHoursColor } from './shadows.js';
import { PLANNERS, PlanLayer, planParams, summaryText } from './plan.js';
import { ReplayLayer, MODE_COLORS } from './replay.js';
import { isoWithOffset, localDay, parseIso, parseOffset } from './time.js';

const $ = (id) => document.getElementById(id);
const params = new URLSearchParams(location.search);
const fixedOffset = parseOffset(params.get('tz'));
const MAX_CELLS = Number(params.get('cells')) || 40000;

const hook = {
  state: 'loading', error: null, timings: {}, info: null, times: [], tiles: null,
  shadow: { time: null, height: null, updates: 0, busy: false, shaded: 0, cells: 0 },
  sunHours: null, picked: null, lastRequest: null, lastPlan: null, plans: 0, planError: null,
  replay: { loaded: false, t: 0, duration: 0, playing: false, ended: false, switchesShown: [] },
};
window.helio = hook;

const rpc = new Rpc(tokenFromFragment(location.hash));
rpc.onRequest = (r) => { if (r.method === 'plan') hook.lastRequest = r; };
const view = new SceneView($('canvas'));
const ground = new GroundLayer(view);
const planLayer = new PlanLayer(view);
let tileLoader = null;
let replayLayer = null;

function status(text) { $('status').textContent = text; }

function fail(where, e) {
  hook.error = `${where}: ${e.message}`;
  status(hook.error);
  console.error(hook.error);
}

// The atlas's slot times (POSIX ms) from `info` (a list of slots, or start, end and step);
// when `info` has none, those of ?slots=, or every 15 min of the day ?date= (default today).
function slotTimes(info) {
  const b = info.bundle ?? {};
  const a = [b.atlas_slots, b.atlas_range, b.atlas].find((x) => x && typeof x === 'object');
  if (a && typeof a === 'object') {
    if (Array.isArray(a.slots) && a.slots.length) return a.slots.map((s) => (typeof s === 'number' ? s * 1000 : Date.parse(s.time_utc ?? s)));
    const start = Date.parse(a.start_utc ?? a.start), end = Date.parse(a.end_utc ?? a.end), step = (a.step_s ?? 900) * 1000;
    if (Number.isFinite(start) && Number.isFinite(end)) {
      const out = [];
      for (let t = start; t <= end + 1; t += step) out.push(t);
      return out;
    }
  }
  // ?slots=START/END/STEP_MIN, e.g. 2026-06-21T04:00+02:00/2026-06-21T22:00+02:00/30: the
  // atlas's slots when the server does not say them.
  const sl = (params.get('slots') || '').split('/');
  if (sl.length === 3) {
    const [start, end, step] = [parseIso(sl[0]), parseIso(sl[1]), Number(sl[2]) * 60000];
    if (Number.isFinite(start) && Number.isFinite(end) && step > 0) {
      const out = [];
      for (let t = start; t <= end; t += step) out.push(t);
      return out;
    }
  }
  const day = params.get('date') || localDay(Date.now(), fixedOffset);
  const t0 = parseIso(`${day}T00:00:00${isoWithOffset(Date.parse(`${day}T12:00:00Z`), fixedOffset).slice(19)}`);
  return Array.from({ length: 96 }, (_, k) => t0 + k * 900000);
}

async function loadScene(info) {
  const b = info.bundle;
  if (b?.kind === 'city') {
    const list = await rpc.get('api/tiles');
    view.offset = list.reference_offset;
    tileLoader = new TileLoader(view, rpc, list);
    view.extendBox(tileLoader.viewBox());
    if (tileLoader.tiles.length) view.focus = tileLoader.busiestBox(list.tile_size_m ?? 500).intersect(view.box);
    hook.tiles = () => tileLoader.state();
    tileLoader.onLoaded = () => { $('scene-info').textContent = sceneText(info); };
    view.onViewChange(() => tileLoader.update());
    // The shadow window follows the view: redrawn once the camera has rested half a second.
    let rest = null;
    view.onViewChange(() => {
      clearTimeout(rest);
      rest = setTimeout(() => { if (hook.state === 'ready' && shadowGridKey() !== hook.gridCache?.key) updateShadows(); }, 500);
    });
    view.topDown();
    // Tiles near the centre first; the shadow grid is the view's window (see shadowGrid).
    await new Promise((resolve) => {
      const check = () => (tileLoader.loadedCount > 0 || !tileLoader.tiles.length ? resolve() : setTimeout(check, 50));
      check();
    });
  } else {
    const glb = await rpc.get('api/scene.glb', 'buffer');
    if (!glb) throw new Error('GET api/scene.glb: the server has no scene');
    const root = await view.addGlb(glb);
    view.extendBox(viewBoxFromThree(new THREE.Box3().setFromObject(root)));
    view.topDown();
  }
}

function sceneText(info) {
  const b = info.bundle;
  if (!b) return 'no bundle';
  const base = `${b.kind ?? 'bundle'} ${b.bundle_id}, ${b.crs}, lat ${b.origin.lat_deg.toFixed(4)} lon ${b.origin.lon_deg.toFixed(4)}`;
  if (tileLoader) return `${base}; tiles ${tileLoader.loadedCount} of ${tileLoader.tiles.length} loaded`;
  let n = 0;
  view.buildings.traverse((o) => { n += o.isMesh ? 1 : 0; });
  return `${base}; ${n} building meshes`;
}

// The grid of the ground layers: the whole scene for a bundle; for a city, the window of at
// most 1 km around the point the camera looks at, inside the city.
function gridNow() {
  let box = view.box.clone();
  if (tileLoader && view.controls) {
    const t = view.controls.target, c = new THREE.Vector3(t.x, -t.z, 0), h = 500;
    box = new THREE.Box3(c.clone().addScalar(-h), c.clone().addScalar(h)).intersect(view.box);
  }
  const g = makeGrid(box, MAX_CELLS);
  return { g, key: `${g.xmin},${g.ymin},${g.nx},${g.ny},${g.cell}` };
}
const shadowGridKey = () => gridNow().key;

function shadowGrid() {
  const { g, key } = gridNow();
  if (hook.gridCache?.key === key) return hook.gridCache.grid;
  hook.gridCache = { key, grid: g, occupied: new Map() };
  return g;
}

async function occupiedAt(grid, z) {
  const cache = hook.gridCache.occupied;
  if (!cache.has(z)) cache.set(z, await batch(rpc, 'occupied', gridPoints(grid, view.offset, z), {}, hook.info.limits));
  return cache.get(z);
}

const height = () => Number($('height').value);
const slotIso = (k) => isoWithOffset(hook.times[k], fixedOffset);

// Shadows at the slider's time: one update runs at a time; a newer wish runs after it.
let wantShadow = 0;
async function updateShadows() {
  wantShadow++;
  if (hook.shadow.busy) return;
  hook.shadow.busy = true;
  try {
    let done = -1;
    while (done !== wantShadow) {
      done = wantShadow;
      await shadowOnce(Number($('time-slider').value), height());
    }
  } catch (e) {
    fail('shadows', e);
  } finally {
    hook.shadow.busy = false;
  }
}

async function shadowOnce(k, z) {
  const iso = slotIso(k);
  $('time-label').textContent = iso;
  const sun = await rpc.call('sun', { time: iso });
  view.setSun(sun.direction_enu, sun.above_horizon);
  $('sun-label').textContent = `sun azimuth ${sun.azimuth_deg.toFixed(1)}°, elevation ${sun.elevation_deg.toFixed(1)}°`;
  if (!$('departure').dataset.edited) $('departure').value = iso;
  if (hook.sunHours?.visible || !$('shadow-show').checked) return;
  const grid = shadowGrid();
  const occ = await occupiedAt(grid, z);
  const lit = await batch(rpc, 'sunlit', gridPoints(grid, view.offset, z), { time: iso }, hook.info.limits);
  ground.show(grid, z, shadowColor(lit, occ));
  let shaded = 0;
  for (let i = 0; i < lit.length; i++) shaded += !lit[i] && !occ[i];
  Object.assign(hook.shadow, { time: iso, height: z, shaded, cells: lit.length, grid, sun, lit, occupied: occ, updates: hook.shadow.updates + 1 });
}

// Sun hours of a day at the chosen height: the day's slots' sunlit batches summed, each slot
// counting for the spacing to the next one (the atlas step).
async function sunHours() {
  const day = $('sunhours-day').value, z = height();
  const slots = hook.times.map((t, k) => k).filter((k) => localDay(hook.times[k], fixedOffset) === day);
  if (!slots.length) return;
  const stepH = (hook.times.length > 1 ? hook.times[1] - hook.times[0] : 900000) / 3600000;
  const grid = shadowGrid(), pts = gridPoints(grid, view.offset, z);
  const occ = await occupiedAt(grid, z);
  const hours = new Float64Array(pts.length);
  // Three slots in flight at a time: the server answers one while the page reads another.
  for (let n = 0; n < slots.length; n += 3) {
    $('sunhours-info').textContent = `slot ${n + 1} of ${slots.length}...`;
    const lits = await Promise.all(slots.slice(n, n + 3).map((k) => batch(rpc, 'sunlit', pts, { time: slotIso(k) }, hook.info.limits)));
    for (const lit of lits) for (let i = 0; i < lit.length; i++) hours[i] += lit[i] * stepH;
  }
  let max = 0;
  for (let i = 0; i < hours.length; i++) if (!occ[i]) max = Math.max(max, hours[i]);
  ground.show(grid, z, sunHoursColor(hours, occ, max));
  $('sunhours-legend').hidden = false;
  $('sunhours-max').textContent = `${max.toFixed(2)} h`;
  $('sunhours-info').textContent = `${day} at ${z} m: ${slots.length} slots of ${(stepH * 60).toFixed(0)} min, cells of ${grid.cell} m`;
  hook.sunHours = { visible: true, day, height: z, slots: slots.length, slotTimes: slots.map(slotIso), stepH, maxHours: max, grid, hours: Array.from(hours), occupied: Array.from(occ) };
}

function hideSunHours() {
  if (hook.sunHours) hook.sunHours.visible = false;
  $('sunhours-legend').hidden = true;
  $('sunhours-info').textContent = '';
  updateShadows();
}

function setupTime() {
  const s = $('time-slider');
  s.max = String(hook.times.length - 1);
  // Start at the slot nearest local noon of the first day.
  const noon = hook.times.findIndex((t) => isoWithOffset(t, fixedOffset).slice(11, 13) === '12');
  s.value = String(Math.max(0, noon));
  s.addEventListener('input', updateShadows);
  $('height').addEventListener('change', () => (hook.sunHours?.visible ? sunHours() : updateShadows()));
  $('shadow-show').addEventListener('change', () => ($('shadow-show').checked ? updateShadows() : ground.hide()));
  const days = [...new Set(hook.times.map((t) => localDay(t, fixedOffset)))];
  $('sunhours-day').innerHTML = days.map((d) => `<option>${d}</option>`).join('');
  $('sunhours-run').addEventListener('click', () => sunHours().catch((e) => fail('sun hours', e)));
  $('sunhours-hide').addEventListener('click', hideSunHours);
  $('departure').addEventListener('input', () => { $('departure').dataset.edited = '1'; });
  let timer = null;
  $('animate').addEventListener('click', () => {
    if (timer) { clearInterval(timer); timer = null; $('animate').classList.remove('active'); return; }
    $('animate').classList.add('active');
    timer = setInterval(() => {
      if (hook.shadow.busy) return;  // the next slot once this one is drawn
      s.value = String((Number(s.value) + 1) % hook.times.length);
      updateShadows();
    }, 250);
  });
}

// Clicks (a press and release within 4 px) pick start or goal when asked, a building otherwise.
let picking = null;
const plan = { start: null, goal: null };

function setupClicks() {
  let down = null;
  const c = $('canvas');
  c.addEventListener('pointerdown', (e) => { down = [e.clientX, e.clientY]; });
  c.addEventListener('pointerup', (e) => {
    if (!down || Math.hypot(e.clientX - down[0], e.clientY - down[1]) > 4) return;
    down = null;
    if (picking) return pickEndpoint(e);
    const b = view.pickBuilding(e.clientX, e.clientY);
    hook.picked = b;
    $('pick-info').textContent = b
      ? `building ${b.building_id}, height ${Number(b.height_m).toFixed(2)} m`
      : 'no building there';
  });
  for (const which of ['start', 'goal']) {
    $(`pick-${which}`).addEventListener('click', () => {
      picking = picking === which ? null : which;
      $('pick-start').classList.toggle('active', picking === 'start');
      $('pick-goal').classList.toggle('active', picking === 'goal');
    });
  }
}

const isCity = () => hook.info?.bundle?.kind === 'city';

function pickEndpoint(e) {
  // Heights in the panel are above the scene's base (a city: reference_offset's height). The
  // point is a server point: the view point plus the offset (a city's CRS metres).
  const z = Number($('plan-z').value) + view.offset[2];
  const p = view.pointAtHeight(e.clientX, e.clientY, z);
  if (!p) return;
  // Decimetres: the request reads as typed, and the same numbers go into a scenario file.
  plan[picking] = [Math.round(p[0] * 10) / 10, Math.round(p[1] * 10) / 10, z];
  picking = picking === 'start' ? 'goal' : null;
  $('pick-start').classList.toggle('active', picking === 'start');
  $('pick-goal').classList.toggle('active', picking === 'goal');
  planLayer.showEndpoints(plan.start, plan.goal);
  const f = (p) => (p ? `(${p.map((v) => v.toFixed(1)).join(', ')})` : '-');
  $('plan-points').textContent = `${isCity() ? `${hook.info.bundle.crs}: ` : ''}start ${f(plan.start)}, goal ${f(plan.goal)}`;
}

async function runPlan() {
  if (!plan.start || !plan.goal) { $('plan-summary').textContent = 'pick a start and a goal first'; return; }
  // The band in the points' heights: above the scene's base, plus its height (a city: CRS).
  const zMin = Number($('plan-z').value) + view.offset[2];
  const zMax = Math.max(Number($('plan-z').value), Number($('plan-zmax').value)) + view.offset[2];
  const { start, goal } = plan;
  const p = planParams({
    planner: $('planner').value, departure: $('departure').value, zMin, zMax,
    resolution: Number($('plan-res').value), start, goal, city: isCity(),
  });
  await sendPlan(p);
}

// Sends a `plan` request and shows its result or error (also the tests' way to send one the
// panel cannot make).
async function sendPlan(p) {
  $('plan-summary').textContent = 'planning...';
  hook.planError = null;
  try {
    const result = await rpc.call('plan', p);
    hook.lastPlan = result;
    hook.plans++;
    planLayer.showPath(result, p.vehicle);
    $('plan-legend').hidden = !(result.path?.length > 1);
    $('plan-summary').textContent = summaryText(result);
  } catch (e) {
    // A refused request (-32602 ...) is the user's to fix, not a page failure: shown, not thrown.
    hook.planError = e.message;
    hook.plans++;
    $('plan-summary').textContent = e.message;
  }
}

function setupPlan() {
  $('planner').innerHTML = PLANNERS.map((n) => `<option>${n}</option>`).join('');
  $('plan-run').addEventListener('click', runPlan);
}

// The replay: the clock runs at the chosen speed; the end stops it and marks it ended.
async function setupReplay() {
  const data = await rpc.get('api/replay');
  if (!data) { $('replay-info').textContent = 'no replay (helio serve --replay SIMDIR)'; return; }
  replayLayer = new ReplayLayer(view, data);
  const r = hook.replay;
  Object.assign(r, { loaded: true, t: replayLayer.t0, start: replayLayer.t0, duration: replayLayer.t1, data });
  $('replay-info').textContent = `${data.scenario}, mode ${data.mode}, ${data.steps.length} steps, outcome ${typeof data.outcome === 'string' ? data.outcome : JSON.stringify(data.outcome)}`;
  $('replay-legend').innerHTML = '<span class="swatch tracking"></span> tracking <span class="swatch reactive"></span> reactive ' +
    '<span class="swatch obstacle"></span> obstacle <span class="swatch detection"></span> detection; rings: mode switches';
  const sc = $('replay-scrubber');
  sc.min = String(replayLayer.t0); sc.max = String(replayLayer.t1); sc.value = sc.min;
  for (const id of ['replay-play', 'replay-pause', 'replay-scrubber']) $(id).disabled = false;
  sc.addEventListener('input', () => { r.playing = false; showReplay(Number(sc.value)); });
  $('replay-play').addEventListener('click', () => {
    if (r.ended) showReplay(replayLayer.t0);
    r.playing = true;
    r.ended = false;
    let last = performance.now();
    const tick = (now) => {
      if (!r.playing) return;
      const t = Math.min(replayLayer.t1, r.t + ((now - last) / 1000) * Number($('replay-speed').value));
      last = now;
      showReplay(t);
      if (t >= replayLayer.t1) { r.playing = false; r.ended = true; return; }
      requestAnimationFrame(tick);
    };
    requestAnimationFrame(tick);
  });
  $('replay-pause').addEventListener('click', () => { r.playing = false; });
  showReplay(replayLayer.t0);
}

function showReplay(t) {
  const r = hook.replay;
  const { state, shown } = replayLayer.show(t);
  r.t = t;
  $('replay-scrubber').value = String(t);
  $('replay-time').textContent = state
    ? `t = ${t.toFixed(2)} s, mode ${state.mode}, battery ${state.battery_j.toFixed(0)} J, ${state.sunlit ? 'sunlit' : 'shaded'}, ${state.detections?.length ?? 0} detections`
    : '-';
  if (shown.length !== r.switchesShown.length) {
    r.switchesShown = shown;
    $('replay-switches').innerHTML = shown.map((s) =>
      `<li style="color:#${(MODE_COLORS[s.to] ?? 0x555555).toString(16).padStart(6, '0')}">t = ${s.t_s.toFixed(2)} s: ${s.from} → ${s.to}</li>`).join('');
  }
}

async function main() {
  try {
    const mark = (k) => { hook.timings[k] = performance.now(); };
    mark('start');
    const info = await rpc.call('info');
    hook.info = info;
    mark('info');
    await loadScene(info);
    mark('scene');
    $('scene-info').textContent = sceneText(info);
    hook.times = slotTimes(info);
    setupTime();
    setupClicks();
    setupPlan();
    $('view-top').addEventListener('click', () => view.topDown());
    $('view-orbit').addEventListener('click', () => view.orbit());
    await setupReplay();
    mark('replay');
    await updateShadows();
    mark('shadows');
    if (hook.error) return;
    hook.state = 'ready';
    status('ready');
  } catch (e) {
    hook.state = 'error';
    fail('start', e);
  }
}

// For the tests and the measuring driver: the view, the frame's pixels, projections.
Object.assign(hook, {
  view,
  topDown: () => view.topDown(),
  orbit: () => view.orbit(),
  readPixels: () => {
    const { width, height, data } = view.readPixels();
    let s = '';
    for (let i = 0; i < data.length; i += 0x8000) s += String.fromCharCode.apply(null, data.subarray(i, i + 0x8000));
    return { width, height, base64: btoa(s) };
  },
  project: (p) => view.project(p),
  updateShadows,
  sendPlan,
  planVisible: (on) => { planLayer.group.visible = on; view.requestRender(); },
});

main();

// CesiumJS (npm's `cesium`, Build/Cesium from node_modules, no network) loads the 3D Tiles 1.1
// tilesets `helio export ... --3dtiles` writes for the fixture's Berlin bundle and city: every
// content loads, none fails, the tileset sits where the bundle's metadata.json puts it, and the
// per-building metadata Cesium reads is the bundle's own (buildings.json, mesh.ply).
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { execFileSync } from 'node:child_process';
import fs from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { env, fixturePaths, screenshotPath } from './fixture.mjs';
import { launch, openPage } from './browser.mjs';
import { decode, variance } from './pixels.mjs';
import { serveCesium } from './cesium/serve.mjs';

const here = path.dirname(fileURLToPath(import.meta.url));
const fx = fixturePaths();
const out = { berlin: path.join(fx.work, 'cesium', 'berlin-3dtiles'), city: path.join(fx.work, 'cesium', 'city-3dtiles') };

// ---- The bundle's own files, read here (the independent side) ----

// Binary little-endian PLY as the bundle writes it (docs/import.md): vertices x, y, z doubles;
// faces a uchar count, uint indices and a uint `building` (the row of buildings.json).
function readPly(file) {
  const buf = fs.readFileSync(file);
  const end = buf.indexOf('end_header\n') + 'end_header\n'.length;
  const header = buf.subarray(0, end).toString('latin1');
  const nv = Number(/element vertex (\d+)/.exec(header)[1]);
  const nf = Number(/element face (\d+)/.exec(header)[1]);
  assert.match(header, /property double x\nproperty double y\nproperty double z\nelement face/);
  assert.match(header, /property list uchar uint vertex_indices\nproperty uint building\nend_header/);
  const v = new Float64Array(3 * nv);
  let o = end;
  for (let i = 0; i < 3 * nv; i++, o += 8) v[i] = buf.readDoubleLE(o);
  const faces = [];
  for (let f = 0; f < nf; f++) {
    const n = buf[o++];
    const idx = [];
    for (let k = 0; k < n; k++, o += 4) idx.push(buf.readUInt32LE(o));
    faces.push({ idx, building: buf.readUInt32LE(o) });
    o += 4;
  }
  assert.equal(o, buf.length, `${file}: trailing bytes`);
  return { v, faces };
}

const P = (mesh, i) => [mesh.v[3 * i], mesh.v[3 * i + 1], mesh.v[3 * i + 2]];

// Per building row: its vertical extent over its faces' vertices.
function extents(mesh, n) {
  const lo = new Array(n).fill(Infinity), hi = new Array(n).fill(-Infinity);
  for (const f of mesh.faces) {
    for (const i of f.idx) {
      const z = mesh.v[3 * i + 2];
      lo[f.building] = Math.min(lo[f.building], z);
      hi[f.building] = Math.max(hi[f.building], z);
    }
  }
  return hi.map((h, b) => h - lo[b]);
}

// z of the triangle a, b, c above (x, y), or null when (x, y) is outside its footprint.
function zAbove(a, b, c, x, y) {
  const d = (b[1] - c[1]) * (a[0] - c[0]) + (c[0] - b[0]) * (a[1] - c[1]);
  if (Math.abs(d) < 1e-12) return null;
  const l1 = ((b[1] - c[1]) * (x - c[0]) + (c[0] - b[0]) * (y - c[1])) / d;
  const l2 = ((c[1] - a[1]) * (x - c[0]) + (a[0] - c[0]) * (y - c[1])) / d;
  const l3 = 1 - l1 - l2;
  if (l1 < 0 || l2 < 0 || l3 < 0) return null;
  return l1 * a[2] + l2 * b[2] + l3 * c[2];
}

// Roof points to pick from straight above: per building, the centre of its highest flat
// triangle whose centre is at least 2 m from every edge (two pixels at the test's view), kept
// only if no other face lies above it (brute force over every face of mesh.ply: not a floor under
// a pitched roof, nor under a neighbour's overhang).
function roofPoints(mesh, count) {
  const best = new Map();
  for (const f of mesh.faces) {
    if (f.idx.length !== 3) continue;
    const [a, b, c] = f.idx.map((i) => P(mesh, i));
    const u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]], w = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
    const nz = u[0] * w[1] - u[1] * w[0];
    const area2 = Math.hypot(u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], nz);
    if (area2 === 0 || Math.abs(nz) / area2 < 0.98) continue;
    const edges = [[a, b], [b, c], [c, a]].map(([p, q]) => Math.hypot(q[0] - p[0], q[1] - p[1]));
    if (Math.min(...edges.map((e) => Math.abs(nz) / e / 3)) < 2) continue;
    const centre = [0, 1, 2].map((k) => (a[k] + b[k] + c[k]) / 3);
    const prev = best.get(f.building);
    if (!prev || centre[2] > prev[2]) best.set(f.building, centre);
  }
  const clear = [...best].filter(([, p]) => mesh.faces.every((f) => {
    const z = zAbove(...f.idx.map((i) => P(mesh, i)), p[0], p[1]);
    return z === null || z < p[2] + 0.01;
  }));
  clear.sort((x, y) => x[0] - y[0]);
  const step = Math.max(1, Math.floor(clear.length / count));
  return clear.filter((_, k) => k % step === 0).slice(0, count).map(([building, point]) => ({ building, point }));
}

const meta = JSON.parse(fs.readFileSync(path.join(fx.bundle, 'metadata.json'), 'utf8'));
const rows = JSON.parse(fs.readFileSync(path.join(fx.bundle, 'buildings.json'), 'utf8'));
const mesh = readPly(path.join(fx.bundle, 'mesh.ply'));
const heights = extents(mesh, rows.length);
const origin = meta.origin;
const bboxCentre = [0, 1, 2].map((k) => (meta.bbox.min[k] + meta.bbox.max[k]) / 2);

// Horizontal metres between two WGS 84 points a few km apart at most (the ellipsoid's radii of
// curvature at a's latitude; far below a millimetre of error at this tile's size).
function groundDistance(a, b) {
  const A = 6378137, e2 = 6.69437999014e-3, phi = a.lat * Math.PI / 180;
  const s = 1 - e2 * Math.sin(phi) ** 2;
  const N = A / Math.sqrt(s), M = A * (1 - e2) / s ** 1.5;
  const dn = (b.lat - a.lat) * Math.PI / 180 * M;
  const de = (b.lon - a.lon) * Math.PI / 180 * N * Math.cos(phi);
  return Math.hypot(de, dn);
}
// The WGS 84 point `e`, `n` metres east and north of `o` (the inverse of the above, to first order).
function offset(o, e, n) {
  const A = 6378137, e2 = 6.69437999014e-3, phi = o.lat * Math.PI / 180;
  const s = 1 - e2 * Math.sin(phi) ** 2;
  const N = A / Math.sqrt(s), M = A * (1 - e2) / s ** 1.5;
  return { lat: o.lat + n / M * 180 / Math.PI, lon: o.lon + e / (N * Math.cos(phi)) * 180 / Math.PI };
}

function contentUris(tileset) {
  const uris = [];
  const visit = (t) => { if (t.content) uris.push(t.content.uri); (t.children || []).forEach(visit); };
  visit(tileset.root);
  return uris;
}

let server, browser, pg, base;

before(async () => {
  fs.mkdirSync(path.join(fx.work, 'cesium'), { recursive: true });
  for (const [what, dir] of [[fx.bundle, out.berlin], [fx.city, out.city]]) {
    execFileSync(env.helio(), ['export', what, '--3dtiles', dir], { stdio: ['ignore', 'ignore', 'inherit'] });
  }
  server = await serveCesium({ berlin: out.berlin, city: out.city });
  base = `http://127.0.0.1:${server.address().port}`;
  browser = await launch();
  // The page as cesium/serve.mjs prints it for a person: ?tileset= loads it and zooms to it.
  pg = await openPage(browser, `${base}/page/?tileset=/berlin/tileset.json`,
    () => window.cesiumTest && (window.cesiumTest.shown || window.cesiumTest.state === 'error'), { width: 960, height: 560 });
  const s = await pg.page.evaluate(() => ({ state: window.cesiumTest.state, error: window.cesiumTest.error, version: window.cesiumTest.version }));
  assert.equal(s.state, 'ready', s.error);
  // The CesiumJS running is the one package.json pins (docs/gis.md names it).
  assert.equal(s.version, JSON.parse(fs.readFileSync(path.join(here, '../package.json'), 'utf8')).devDependencies.cesium);
});
after(async () => {
  if (browser) await browser.close();
  if (server) await new Promise((r) => server.close(r));
});

// Requests anywhere but the test's server (data: and blob: URLs are the page's own).
const offsite = () => pg.requests.filter((u) => !u.startsWith(`${base}/`) && !/^(data|blob):/.test(u));

// Looks straight down on the bundle's box centre from 1000 m above its origin (the whole tile in
// view) and waits for Cesium to report every tile loaded.
async function lookDown() {
  const { page } = pg;
  const c = offset(origin, bboxCentre[0], bboxCentre[1]);
  await page.evaluate(([lon, lat, h]) => window.cesiumTest.lookDown(lon, lat, h), [c.lon, c.lat, origin.h + 1000]);
  await page.waitForFunction(() => window.cesiumTest.settled(), null, { timeout: 60000 });
  return page.evaluate(() => window.cesiumTest.events);
}

// Loads /NAME/tileset.json in place of the page's and looks down on it.
async function load(name) {
  await pg.page.evaluate(() => window.cesiumTest.remove());
  await pg.page.evaluate((u) => window.cesiumTest.load(u), `${base}/${name}/tileset.json`);
  return lookDown();
}

// The roof points (bundle ENU, placed by Cesium's own east-north-up frame at metadata.json's
// origin), picked by Cesium: each names its building, with its mesh.ply height, and the depth
// position Cesium reports there is the roof point to 0.25 m.
async function checkPicks(label) {
  const picks = roofPoints(mesh, 4);
  assert.equal(picks.length, 4, 'roof points');
  let worst = 0;
  for (const { building, point } of picks) {
    const r = await pg.page.evaluate(([o, p]) => window.cesiumTest.pickEnu(o, p), [origin, point]);
    const where = `${label}: roof of ${rows[building].id} at ENU ${point.map((x) => x.toFixed(1))}, pixel ${JSON.stringify(r.px)}`;
    assert.ok(r.feature, `${where}: nothing picked`);
    assert.equal(r.feature.building_id, rows[building].id, where);
    assert.ok(Math.abs(r.feature.height_m - heights[building]) < 0.05, `${where}: height_m ${r.feature.height_m} vs ${heights[building]}`);
    assert.ok(r.position, `${where}: no pickPosition (scene.pickPositionSupported false?)`);
    const miss = Math.hypot(...r.position.map((x, k) => x - point[k]));
    assert.ok(miss < 0.25, `${where}: Cesium's pickPosition ${r.position.map((x) => x.toFixed(2))}`);
    worst = Math.max(worst, miss);
  }
  console.log(`cesium: ${label}: ${picks.length} picks, pickPosition at most ${worst.toFixed(2)} m from the roof point`);
  return picks.length;
}

test('CesiumJS loads the Berlin bundle\'s tileset on the page serve.mjs prints: every tile, in place, the bundle\'s buildings, a click names one', async () => {
  const { page, errors } = pg;
  const tileset = JSON.parse(fs.readFileSync(path.join(out.berlin, 'tileset.json'), 'utf8'));
  // First at Cesium's zoomTo view (the page's own, for a person), then from straight above.
  assert.equal(new URL(await page.evaluate(() => window.cesiumTest.tileset.resource.url), base).href, `${base}/berlin/tileset.json`);
  await page.waitForFunction(() => window.cesiumTest.settled(), null, { timeout: 60000 });
  await page.screenshot({ path: screenshotPath('cesium_berlin_zoomto') });
  const ev = await lookDown();
  assert.deepEqual(ev.failed, []);
  const uris = contentUris(tileset);
  assert.equal(uris.length, 1, 'a bundle\'s tileset has one content');
  assert.deepEqual(ev.loaded.map((u) => new URL(u, `${base}/berlin/`).pathname).sort(), uris.map((u) => `/berlin/${u}`).sort());

  // Placement: Cesium's bounding-sphere centre against metadata.json's origin and bbox.
  const sc = await page.evaluate(() => window.cesiumTest.sphereCentre());
  const want = offset(origin, bboxCentre[0], bboxCentre[1]);
  const dh = groundDistance(want, sc);
  assert.ok(dh < 1, `sphere centre ${dh.toFixed(3)} m from metadata.json's bbox centre`);
  assert.ok(Math.abs(sc.h - (origin.h + bboxCentre[2])) < 1, `sphere centre ${sc.h} m high, bbox centre ${origin.h + bboxCentre[2]} m`);
  const half = [0, 1, 2].map((k) => (meta.bbox.max[k] - meta.bbox.min[k]) / 2);
  assert.ok(Math.abs(sc.radius - Math.hypot(...half)) < 1, `radius ${sc.radius} vs the bbox's half diagonal ${Math.hypot(...half)}`);

  // Every feature through content.getFeature(i): one per buildings.json row (buildings and
  // parts), with its id, parent, source height and the vertical extent of its faces in mesh.ply.
  const feats = await page.evaluate(() => window.cesiumTest.features());
  assert.equal(feats.length, rows.length);
  assert.equal(feats.length, meta.meshes);
  const byId = new Map(feats.map((f) => [f.building_id, f]));
  assert.equal(byId.size, rows.length, 'building ids are unique');
  rows.forEach((r, b) => {
    const f = byId.get(r.id);
    assert.ok(f, `${r.id} is a feature`);
    assert.ok(Math.abs(f.height_m - heights[b]) < 1e-3, `${r.id}: height_m ${f.height_m}, mesh.ply ${heights[b]}`);
    assert.ok(Math.abs(f.source_height_m - r.height_m) < 1e-9, `${r.id}: source_height_m ${f.source_height_m}, buildings.json ${r.height_m}`);
    assert.equal(f.parent_id ?? '', r.parent_id ?? '', `${r.id}: parent_id`);
  });

  const n = await checkPicks('bundle');
  // A real mouse click on two roofs: the page's panel names the building and its height.
  const roofs = roofPoints(mesh, 2);
  assert.equal(roofs.length, 2);
  for (const { building, point } of roofs) {
    const px = await page.evaluate(([o, q]) => window.cesiumTest.project(o, q), [origin, point]);
    await page.mouse.click(px.x, px.y);
    assert.equal(await page.locator('#info').textContent(), `${rows[building].id}: ${heights[building].toFixed(2)} m high`);
  }
  const frame = decode(await page.evaluate(() => window.cesiumTest.readPixels()));
  assert.ok(frame.width > 100 && frame.height > 100);
  assert.ok(variance(frame) > 200, `pixel variance ${variance(frame)}`);
  await page.screenshot({ path: screenshotPath('cesium_berlin') });
  assert.deepEqual(errors, []);
  assert.deepEqual(offsite(), [], 'every request went to the test\'s server');
  console.log(`cesium: Berlin bundle: ${ev.loaded.length} content(s), ${feats.length} features, ${n} picks, variance ${variance(frame).toFixed(0)}`);
});

test('CesiumJS loads the city\'s tileset: one content per tile with buildings, every building once', async () => {
  const { page, errors } = pg;
  const tileset = JSON.parse(fs.readFileSync(path.join(out.city, 'tileset.json'), 'utf8'));
  const ev = await load('city');
  assert.deepEqual(ev.failed, []);
  const city = JSON.parse(fs.readFileSync(path.join(fx.city, 'city.json'), 'utf8'));
  const uris = contentUris(tileset);
  assert.equal(uris.length, city.tiles.filter((t) => t.buildings > 0).length, 'one content per tile owning buildings');
  assert.deepEqual(ev.loaded.map((u) => new URL(u, `${base}/city/`).pathname).sort(), uris.map((u) => `/city/${u}`).sort());

  // The city holds the same buildings as the bundle (the same file): its sphere centre is the
  // bundle's box centre from the bundle's metadata.json, though in another tile's frame.
  const sc = await page.evaluate(() => window.cesiumTest.sphereCentre());
  const dh = groundDistance(offset(origin, bboxCentre[0], bboxCentre[1]), sc);
  assert.ok(dh < 1, `city sphere centre ${dh.toFixed(3)} m from the bundle's bbox centre`);

  // Every mesh id of the city's tiles (their buildings.json, neighbours' copies included)
  // exactly once among the features, each owned by a tile of city.json that lists it.
  const listed = new Map();
  for (const t of city.tiles) {
    for (const r of JSON.parse(fs.readFileSync(path.join(fx.city, t.file, 'buildings.json'), 'utf8'))) {
      if (!listed.has(r.id)) listed.set(r.id, new Set());
      listed.get(r.id).add(t.id);
    }
  }
  const feats = await page.evaluate(() => window.cesiumTest.features());
  assert.equal(feats.length, listed.size);
  assert.deepEqual(feats.map((f) => f.building_id).sort(), [...listed.keys()].sort());
  for (const f of feats) assert.ok(listed.get(f.building_id).has(f.tile), `${f.building_id} owned by ${f.tile}`);
  // Heights: the bundle's mesh.ply extents (the same file imported in another tile's frame, whose
  // up differs from the bundle's by under 1e-4 rad over these few hundred metres).
  const row = new Map(rows.map((r, b) => [r.id, b]));
  let worst = 0;
  for (const f of feats) {
    const d = Math.abs(f.height_m - heights[row.get(f.building_id)]);
    assert.ok(d < 0.01, `${f.building_id}: city height_m ${f.height_m}, bundle mesh.ply ${heights[row.get(f.building_id)]}`);
    worst = Math.max(worst, d);
  }
  console.log(`cesium: city: height_m at most ${worst.toFixed(4)} m from the bundle's mesh.ply extents`);

  const n = await checkPicks('city');
  const frame = decode(await page.evaluate(() => window.cesiumTest.readPixels()));
  assert.ok(variance(frame) > 200, `pixel variance ${variance(frame)}`);
  assert.deepEqual(errors, []);
  assert.deepEqual(offsite(), [], 'every request went to the test\'s server');
  console.log(`cesium: city: ${ev.loaded.length} contents, ${feats.length} features, ${n} picks, variance ${variance(frame).toFixed(0)}`);
});

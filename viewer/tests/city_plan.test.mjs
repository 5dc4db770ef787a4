// Planning on a city of tiles (`helio serve CITY --atlas ATLASDIR --http`): two clicks in two
// different tiles and *Plan* send CRS points ({"crs": [e, n, h]}), the band in CRS heights and
// margin_m; the path the page gets and draws is the one the server returns for the same request
// sent by this test, and, checked without the server's plan code, its vertices and the points
// along its legs are free by the server's `occupancy` while the straight line is not, the ends
// are at the clicked points, the summary's length is the CRS path's. A local [x, y, z] start is
// refused (-32602) and the message shown.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { fixturePaths, startServe, screenshotPath, CITY_SLOTS_QUERY } from './fixture.mjs';
import { startViewer } from './browser.mjs';
import { decode } from './pixels.mjs';

const fx = fixturePaths();
let v, list;
before(async () => {
  v = await startViewer(startServe, fx.city, ['--atlas', fx.cityAtlas], { query: CITY_SLOTS_QUERY });
  list = await (await fetch(`${v.serve.url}api/tiles`)).json();
});
after(async () => { if (v) assert.equal(await v.close(), 0); });

const ALT = 40, TOP = 60, RES = 8;  // panel heights above reference_offset's height; lattice

async function rpc(method, params) {
  const res = await fetch(`${v.serve.url}rpc`, {
    method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify({ id: 1, method, params }),
  });
  return res.json();
}

const tileOf = (p) => list.tiles.find((t) => p[0] >= t.min[0] && p[0] < t.max[0] && p[1] >= t.min[1] && p[1] < t.max[1])?.id;
const dist = (a, b) => Math.hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2]);
// Points every metre or less from a to b, a included.
const line = (a, b) => {
  const m = Math.max(1, Math.ceil(dist(a, b)));
  return Array.from({ length: m }, (_, k) => a.map((c, j) => c + (b[j] - c) * k / m));
};

async function clickAt(page, p) {
  const px = await page.evaluate((q) => window.helio.project(q), p);
  const box = await page.locator('#canvas').boundingBox();
  await page.mouse.click(box.x + px.x, box.y + px.y);
}

// Pixels that change when the plan layer is hidden, against the path's projection: most of them
// lie on it, and it is covered along its length (a path drawn elsewhere, e.g. in CRS metres
// without the offset taken off, changes nothing near it).
async function checkDrawn(page, path) {
  const frame = async (on) => {
    await page.evaluate((o) => window.helio.planVisible(o), on);
    return decode(await page.evaluate(() => window.helio.readPixels()));
  };
  const off = await frame(false), on = await frame(true);
  const px = await page.evaluate((ps) => ps.map((p) => window.helio.project(p)), path.map((q) => q.position));
  const { width, height } = on, changed = new Uint8Array(width * height);
  let n = 0;
  for (let k = 0; k < changed.length; k++) {
    const i = 4 * k;
    changed[k] = Math.abs(on.data[i] - off.data[i]) + Math.abs(on.data[i + 1] - off.data[i + 1]) + Math.abs(on.data[i + 2] - off.data[i + 2]) > 30;
    n += changed[k];
  }
  const segDist = (x, y) => {
    let d = Infinity;
    for (let i = 0; i + 1 < px.length; i++) {
      const a = px[i], b = px[i + 1], dx = b.x - a.x, dy = b.y - a.y, l2 = dx * dx + dy * dy;
      const t = l2 > 0 ? Math.min(1, Math.max(0, ((x - a.x) * dx + (y - a.y) * dy) / l2)) : 0;
      d = Math.min(d, Math.hypot(x - a.x - t * dx, y - a.y - t * dy));
    }
    return d;
  };
  let near = 0;
  for (let k = 0; k < changed.length; k++) if (changed[k] && segDist(k % width + 0.5, Math.floor(k / width) + 0.5) <= 4) near++;
  assert.ok(n > 50, `${n} pixels changed by the path`);
  assert.ok(near >= 0.95 * n, `${near} of ${n} changed pixels within 4 px of the path`);
  let samples = 0, covered = 0;
  for (let i = 0; i + 1 < px.length; i++) {
    const a = px[i], b = px[i + 1], steps = Math.max(1, Math.floor(Math.hypot(b.x - a.x, b.y - a.y) / 3));
    for (let s = 0; s < steps; s++) {
      const x = Math.round(a.x + (b.x - a.x) * s / steps), y = Math.round(a.y + (b.y - a.y) * s / steps);
      samples++;
      let hit = false;
      for (let dy = -2; dy <= 2 && !hit; dy++) for (let dx = -2; dx <= 2 && !hit; dx++) {
        const xx = x + dx, yy = y + dy;
        hit = xx >= 0 && yy >= 0 && xx < width && yy < height && changed[yy * width + xx] === 1;
      }
      covered += hit;
    }
  }
  assert.ok(covered >= 0.9 * samples, `${covered} of ${samples} points along the path drawn`);
}

for (const [planner, start, goal] of [
  // Both lines pass a tower near (391655, 5817930) that reaches above the band's floor.
  ['astar', [391300, 5817930], [391900, 5817930]],
  ['energy_optimal', [391250, 5817915], [391850, 5817945]],
]) {
  test(`a city: two clicks in two tiles and ${planner} give the server's CRS path, drawn`, async () => {
    const { page, errors } = v;
    assert.equal(await page.evaluate(() => window.helio.state), 'ready', await page.evaluate(() => window.helio.error));
    const off = list.reference_offset, h = off[2] + ALT;
    assert.notEqual(tileOf(start), tileOf(goal), 'start and goal in different tiles');
    await page.evaluate(() => window.helio.topDown());
    await page.selectOption('#planner', planner);
    await page.fill('#plan-z', String(ALT));
    await page.fill('#plan-zmax', String(TOP));
    await page.fill('#plan-res', String(RES));
    await page.click('#pick-start');
    await clickAt(page, [...start, h]);
    await clickAt(page, [...goal, h]);
    const n = await page.evaluate(() => window.helio.plans);
    await page.click('#plan-run');
    await page.waitForFunction((k) => window.helio.plans > k, n, { timeout: 30000 });
    assert.equal(await page.evaluate(() => window.helio.planError), null);
    const req = await page.evaluate(() => window.helio.lastRequest);
    const got = await page.evaluate(() => window.helio.lastPlan);
    await page.screenshot({ path: screenshotPath(planner === 'astar' ? 'city_plan' : `city_plan_${planner}`) });

    // The request: CRS points where the clicks were aimed (a pixel of this view is about 2 m);
    // the band the panel's heights above reference_offset's height, in the same CRS heights,
    // and the points on its floor (the server widens the band it takes into the frame tile to
    // hold them: the Earth's curvature puts the far one centimetres below it there).
    const p = req.params;
    assert.equal(p.planning.planner, planner);
    assert.equal(p.vehicle.z_min_m, h);
    assert.equal(p.vehicle.z_max_m, off[2] + TOP);
    const clicked = [p.mission.start.crs, p.mission.goal.crs];
    for (const [a, b] of [[clicked[0], start], [clicked[1], goal]]) {
      assert.ok(Array.isArray(a) && Math.hypot(a[0] - b[0], a[1] - b[1]) < 3.0, `clicked ${a}, aimed at ${b}`);
      assert.equal(a[2], h, `clicked at height ${a[2]}, band from ${h}`);
    }
    assert.equal(p.margin_m, 150);
    assert.equal(got.status, 'found', got.reason);
    assert.ok(got.path.length >= 2);

    // The same request sent by the test gives the same path.
    const want = await rpc('plan', p);
    assert.equal(want.error, undefined, JSON.stringify(want.error));
    assert.equal(got.path.length, want.result.path.length, 'vertex count');
    got.path.forEach((g, i) => {
      const w = want.result.path[i];
      for (let c = 0; c < 3; c++) assert.ok(Math.abs(g.position[c] - w.position[c]) <= 1e-6, `vertex ${i}: ${g.position} vs ${w.position}`);
      assert.ok(Math.abs(g.battery_j - w.battery_j) <= 1e-6, `battery at vertex ${i}`);
      assert.equal(g.sunlit, w.sunlit, `sunlit at vertex ${i}`);
    });
    assert.deepEqual(got.frame, want.result.frame);
    assert.equal(got.frame.crs, list.crs);
    // The frame is the start's tile.
    assert.equal(got.frame.tile, tileOf(start));

    // Independent of the plan code: every vertex is free by `occupancy` at its CRS point, the
    // ends are within a lattice spacing of the clicked points, the path goes from one tile to
    // the other, and its CRS length is the summary's (to 0.1 %: the CRS's scale factor).
    const pos = got.path.map((q) => q.position);
    const occ = await rpc('occupancy', { points: pos });
    occ.result.occupancy.forEach((o, i) => assert.equal(o, 'free', `vertex ${i} at ${pos[i]}`));
    // So are the points every metre along its legs, while the straight line between the
    // clicked points meets a building: the path goes round it.
    const along = [];
    for (let i = 0; i + 1 < pos.length; i++) along.push(...line(pos[i], pos[i + 1]));
    const occAlong = (await rpc('occupancy', { points: along })).result.occupancy;
    occAlong.forEach((o, i) => assert.equal(o, 'free', `${along[i]} on the path`));
    const direct = (await rpc('occupancy', { points: line(clicked[0], clicked[1]) })).result.occupancy;
    assert.ok(direct.some((o) => o === 'occupied'), 'the straight line from start to goal is free');
    assert.ok(dist(pos[0], clicked[0]) <= RES, `first vertex ${pos[0]}, clicked ${clicked[0]}`);
    assert.ok(dist(pos.at(-1), clicked[1]) <= RES, `last vertex ${pos.at(-1)}, clicked ${clicked[1]}`);
    assert.equal(tileOf(pos[0]), tileOf(start));
    assert.equal(tileOf(pos.at(-1)), tileOf(goal));
    let len = 0;
    for (let i = 0; i + 1 < pos.length; i++) len += dist(pos[i], pos[i + 1]);
    const L = got.summary.path_length_m;
    assert.ok(Math.abs(len - L) <= 1e-3 * L, `CRS length ${len} m, summary ${L} m`);

    await checkDrawn(page, got.path);
    const text = await page.locator('#plan-summary').textContent();
    assert.ok(text.includes('status        found') && text.includes(`${L.toFixed(1)} m`) &&
      text.includes(`tile ${got.frame.tile}`), text);
    assert.deepEqual(errors.filter((e) => !/404.*\/api\/replay\]$/.test(e)), []);
  });
}

test('a city: a local [x, y, z] start is refused (-32602) and the message shown', async () => {
  const { page } = v;
  const p = await page.evaluate(() => window.helio.lastRequest?.params);
  assert.ok(p, 'a plan was sent before');
  const off = list.reference_offset, s = p.mission.start.crs;
  const local = { ...p, mission: { ...p.mission, start: [s[0] - off[0], s[1] - off[1], s[2] - off[2]] } };
  const direct = await rpc('plan', local);
  assert.equal(direct.error?.code, -32602, JSON.stringify(direct));
  // Refused for its start, not for anything else in the request.
  assert.ok(/start/.test(direct.error.message) && !/margin_m/.test(direct.error.message), direct.error.message);
  const n = await page.evaluate(() => window.helio.plans);
  await page.evaluate((q) => window.helio.sendPlan(q), local);
  await page.waitForFunction((k) => window.helio.plans > k, n, { timeout: 30000 });
  const err = await page.evaluate(() => window.helio.planError);
  assert.ok(err && err.includes('-32602') && err.includes(direct.error.message), err);
  assert.equal(await page.locator('#plan-summary').textContent(), err);
  await page.screenshot({ path: screenshotPath('city_plan_refused') });
});

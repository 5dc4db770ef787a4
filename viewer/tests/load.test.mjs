// (a) The page loads from a real `helio serve --http` with no console error, draws the city
// (the canvas is not blank), and a click on a building names the building the server's own
// ray cast (CGAL, over the city mesh) finds under that pixel, with the height the CityGML file
// gives it; with a token, the page takes it
// from the URL fragment.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { ASSETS, fixturePaths, startServe, screenshotPath, SLOTS_QUERY } from './fixture.mjs';
import fs from 'node:fs';
import path from 'node:path';
import { startViewer, launch, openViewer } from './browser.mjs';
import { decode, variance } from './pixels.mjs';

const fx = fixturePaths();
let v;

before(async () => {
  v = await startViewer(startServe, fx.bundle, ['--atlas', fx.atlas, '--replay', fx.sim], { query: SLOTS_QUERY });
});
after(async () => { if (v) assert.equal(await v.close(), 0, 'helio serve exits 0 on SIGTERM'); });

// The measuredHeight of building (or building part) `id` in the CityGML file, read as text.
const gml = fs.readFileSync(path.join(ASSETS, 'cities/berlin/kreuzberg_3910_5817.gml'), 'utf8');
function gmlHeight(id) {
  const at = gml.indexOf(`gml:id="${id}"`);
  if (at < 0) return null;
  const rest = gml.slice(at + id.length + 9);
  const next = rest.search(/<bldg:(Building|BuildingPart) /);
  const m = /<bldg:measuredHeight[^>]*>([^<]+)</.exec(next < 0 ? rest : rest.slice(0, next));
  return m ? Number(m[1]) : null;
}

async function rpc(method, params) {
  const res = await fetch(`${v.serve.url}rpc`, { method: 'POST', body: JSON.stringify({ id: 1, method, params }) });
  const reply = await res.json();
  assert.equal(reply.error, undefined, JSON.stringify(reply.error));
  return reply.result;
}

test('the page loads with no console errors and draws the city', async () => {
  const { page, errors } = v;
  assert.equal(await page.evaluate(() => window.helio.state), 'ready', await page.evaluate(() => window.helio.error));
  assert.deepEqual(errors, []);
  const f = decode(await page.evaluate(() => window.helio.readPixels()));
  assert.ok(f.width > 100 && f.height > 100);
  // A blank canvas has variance 0; the buildings over the shadow layer give thousands.
  assert.ok(variance(f) > 500, `pixel variance ${variance(f)}`);
  await page.screenshot({ path: screenshotPath('load_top_down') });
  // Every building of the bundle is in the scene, named by its id (the raycast ids below).
  const ids = await page.evaluate(() => {
    const out = [];
    window.helio.view.buildings.traverse((o) => { if (o.userData.building_id !== undefined) out.push(o.userData.building_id); });
    return out;
  });
  assert.ok(ids.length > 100, `${ids.length} buildings in the scene`);

  await page.click('#view-orbit');
  const g = decode(await page.evaluate(() => window.helio.readPixels()));
  assert.ok(variance(g) > 500, `orbit view pixel variance ${variance(g)}`);
  await page.screenshot({ path: screenshotPath('load_orbit') });
  await page.click('#view-top');
  assert.deepEqual(errors, []);
});

test('a click on a building shows the id the server ray cast finds there, and its height', async () => {
  const { page, errors } = v;
  await page.click('#view-top');
  // Points on a coarse grid; the first few whose vertical ray from 500 m hits a roof.
  const hits = [];
  for (let x = -450; x <= 450 && hits.length < 4; x += 60) {
    for (let y = -140; y <= 140 && hits.length < 4; y += 40) {
      const r = await rpc('raycast', { origin: [x, y, 500], direction: [0, 0, -1] });
      if (r.hit && r.building_id && r.point[2] > 3 && gmlHeight(r.building_id) !== null) hits.push({ x, y, r });
    }
  }
  assert.ok(hits.length >= 3, 'roofs found by the ray cast');
  for (const { x, y, r } of hits) {
    const px = await page.evaluate((p) => window.helio.project(p), r.point);
    const box = await page.locator('#canvas').boundingBox();
    await page.mouse.click(box.x + px.x, box.y + px.y);
    const picked = await page.evaluate(() => window.helio.picked);
    assert.ok(picked, `a building at (${x}, ${y})`);
    assert.equal(picked.building_id, r.building_id, `building at (${x}, ${y})`);
    // The height is the source's: the CityGML file's measuredHeight of that building.
    assert.ok(Math.abs(picked.height_m - gmlHeight(r.building_id)) < 1e-3, `height ${picked.height_m} vs ${gmlHeight(r.building_id)}`);
    const text = await page.locator('#pick-info').textContent();
    assert.ok(text.includes(r.building_id) && text.includes(Number(picked.height_m).toFixed(2)), text);
  }
  await page.screenshot({ path: screenshotPath('load_picked_building') });
  assert.deepEqual(errors, []);
});

test('with --token-file the page works with #token=... and says why without it', async () => {
  const token = 'viewer-test-token-0123456789';
  const file = path.join(fx.work, 'token.txt');
  fs.writeFileSync(file, `${token}\n`);
  const serve = await startServe(fx.bundle, ['--atlas', fx.atlas, '--replay', fx.sim, '--token-file', file]);
  const browser = await launch();
  try {
    const ok = await openViewer(browser, `${serve.url}${SLOTS_QUERY}#token=${token}`);
    assert.equal(await ok.page.evaluate(() => window.helio.state), 'ready', await ok.page.evaluate(() => window.helio.error));
    assert.deepEqual(ok.errors, []);
    const bad = await openViewer(browser, `${serve.url}${SLOTS_QUERY}`);
    assert.equal(await bad.page.evaluate(() => window.helio.state), 'error');
    const msg = await bad.page.locator('#status').textContent();
    assert.ok(msg.includes('-32001'), msg);
  } finally {
    await browser.close();
    assert.equal(await serve.stop(), 0);
  }
});

// A city of tiles (`helio serve CITY --atlas ATLASDIR --http`): the page loads the tiles in
// view with no console error, draws them, and its shadow layer is the server's `sunlit` answer
// for the CRS points of its grid.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { fixturePaths, startServe, screenshotPath, CITY_SLOTS_QUERY } from './fixture.mjs';
import { startViewer } from './browser.mjs';
import { decode, variance } from './pixels.mjs';

const fx = fixturePaths();
let v;
before(async () => { v = await startViewer(startServe, fx.city, ['--atlas', fx.cityAtlas], { query: CITY_SLOTS_QUERY }); });
after(async () => { if (v) assert.equal(await v.close(), 0); });

test('a city: its tiles load, are drawn, and the shadow layer is the server\'s sunlit', async () => {
  const { page, errors } = v;
  assert.equal(await page.evaluate(() => window.helio.state), 'ready', await page.evaluate(() => window.helio.error));
  const list = await (await fetch(`${v.serve.url}api/tiles`)).json();
  assert.ok(list.tiles.length >= 2, `${list.tiles.length} tiles`);
  // All of this small city is in the first view: every tile is loaded, and only once.
  await page.waitForFunction((n) => window.helio.tiles().loaded === n && window.helio.tiles().inFlight === 0, list.tiles.length, { timeout: 60000 });
  const f = decode(await page.evaluate(() => window.helio.readPixels()));
  assert.ok(variance(f) > 500, `pixel variance ${variance(f)}`);
  await page.screenshot({ path: screenshotPath('city_top_down') });
  const meshes = await page.evaluate(() => { let n = 0; window.helio.view.buildings.traverse((o) => { n += o.isMesh ? 1 : 0; }); return n; });
  const owned = list.tiles.reduce((a, t) => a + t.buildings, 0);
  assert.ok(meshes >= owned, `${meshes} meshes for ${owned} buildings`);

  // 60 cells of the layer against the server's answer at the same CRS points and time.
  const sh = await page.evaluate(() => ({ ...window.helio.shadow, grid: { ...window.helio.shadow.grid },
    lit: Array.from(window.helio.shadow.lit), occupied: Array.from(window.helio.shadow.occupied), sun: null }));
  const off = list.reference_offset, g = sh.grid;
  const cells = Array.from({ length: 60 }, (_, s) => Math.floor(((s * 7919) % 1000) / 1000 * g.nx * g.ny));
  const pts = cells.map((k) => [off[0] + g.xmin + (k % g.nx + 0.5) * g.cell, off[1] + g.ymin + (Math.floor(k / g.nx) + 0.5) * g.cell, off[2] + sh.height]);
  const res = await (await fetch(`${v.serve.url}rpc`, { method: 'POST', body: JSON.stringify({ id: 1, method: 'sunlit', params: { points: pts, time: sh.time } }) })).json();
  cells.forEach((k, i) => assert.equal(Boolean(sh.lit[k]), res.result.sunlit[i], `cell ${k} at ${pts[i]}`));
  assert.ok(sh.shaded > 0 && sh.shaded < sh.cells, `${sh.shaded} of ${sh.cells} cells shaded`);
  // Served without --replay: the one error is the browser's note of /api/replay's 404.
  assert.deepEqual(errors.filter((e) => !/404.*\/api\/replay\]$/.test(e)), []);
  assert.ok(errors.length <= 1, errors.join('\n'));
});

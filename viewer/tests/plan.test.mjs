// (c) Two clicks on the map and the Plan button give the path that `helio plan SCENARIO.json`
// (in-process, no server) returns for the same request with the bundle as its world: every
// vertex equal to 1e-6 m, and the same battery along it.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { execFileSync } from 'node:child_process';
import fs from 'node:fs';
import path from 'node:path';
import { env, fixturePaths, startServe, screenshotPath, SLOTS_QUERY } from './fixture.mjs';
import { startViewer } from './browser.mjs';

const fx = fixturePaths();
let v;
before(async () => {
  v = await startViewer(startServe, fx.bundle, ['--atlas', fx.atlas, '--replay', fx.sim], { query: SLOTS_QUERY });
});
after(async () => { if (v) assert.equal(await v.close(), 0); });

async function clickAt(page, p) {
  const px = await page.evaluate((q) => window.helio.project(q), p);
  const box = await page.locator('#canvas').boundingBox();
  await page.mouse.click(box.x + px.x, box.y + px.y);
}

// The request the page sent, as a scenario file for `helio plan` with the bundle and atlas as
// its world (docs/scenarios.md), planned in-process; its summary.json.
function planWithCli(params, name) {
  const dir = path.join(fx.work, `plan_${name}`);
  fs.rmSync(dir, { recursive: true, force: true });
  const scenario = { ...params, city: { bundle: fx.bundle, atlas: fx.atlas } };
  const file = path.join(fx.work, `plan_${name}.json`);
  fs.writeFileSync(file, JSON.stringify(scenario, null, 2));
  execFileSync(env.helio(), ['plan', file, '--out', dir], { stdio: ['ignore', 'ignore', 'inherit'] });
  return JSON.parse(fs.readFileSync(path.join(dir, 'summary.json'), 'utf8'));
}

for (const [planner, start, goal] of [
  ['astar', [-400, -100], [300, 120]],
  ['energy_optimal', [-300, 60], [250, -90]],
]) {
  test(`two clicks and ${planner} give the path of helio plan for the same request`, async () => {
    const { page, errors } = v;
    await page.evaluate(() => window.helio.topDown());
    await page.selectOption('#planner', planner);
    await page.fill('#plan-z', '40');
    await page.fill('#plan-zmax', '60');
    await page.fill('#plan-res', '8');
    await page.click('#pick-start');
    await clickAt(page, [...start, 40]);
    await clickAt(page, [...goal, 40]);  // the second click picks the goal
    const n = await page.evaluate(() => window.helio.plans);
    await page.click('#plan-run');
    await page.waitForFunction((k) => window.helio.plans > k, n, { timeout: 60000 });
    assert.equal(await page.evaluate(() => window.helio.planError), null);
    const req = await page.evaluate(() => window.helio.lastRequest);
    const got = await page.evaluate(() => window.helio.lastPlan);
    await page.screenshot({ path: screenshotPath(`plan_${planner}`) });

    // The clicks landed where aimed (within a pixel of the top-down view, about 1 m here).
    assert.equal(req.method, 'plan');
    const p = req.params;
    assert.equal(p.planning.planner, planner);
    for (const [a, b] of [[p.mission.start, start], [p.mission.goal, goal]]) {
      assert.ok(Math.hypot(a[0] - b[0], a[1] - b[1]) < 2.0, `clicked ${a}, aimed at ${b}`);
      assert.equal(a[2], 40);
      assert.ok(a.slice(0, 2).every((c) => Math.abs(c * 10 - Math.round(c * 10)) < 1e-9), `${a} in decimetres`);
    }
    // The departure follows the slider.
    assert.equal(p.mission.departure, await page.locator('#time-label').textContent());
    assert.equal(got.status, 'found', got.reason);

    const want = planWithCli(p, planner);
    assert.equal(want.status, 'found');
    assert.equal(got.path.length, want.path.length, 'vertex count');
    got.path.forEach((g, i) => {
      const w = want.path[i];
      for (let c = 0; c < 3; c++) assert.ok(Math.abs(g.position[c] - w.position[c]) <= 1e-6, `vertex ${i}: ${g.position} vs ${w.position}`);
      assert.ok(Math.abs(g.battery_j - w.battery_j) <= 1e-6, `battery at vertex ${i}`);
      assert.equal(g.sunlit, w.sunlit, `sunlit at vertex ${i}`);
    });
    assert.ok(Math.abs(got.summary.path_length_m - want.summary.path_length_m) <= 1e-6);
    // The summary panel shows the result.
    const text = await page.locator('#plan-summary').textContent();
    assert.ok(text.includes('status        found') && text.includes(`${got.summary.path_length_m.toFixed(1)} m`), text);
    assert.deepEqual(errors, []);
  });
}

test('a refused plan request is shown with the server\'s message', async () => {
  const { page, errors } = v;
  // 0.5 m over the whole tile and a 20 m band: some 55 million lattice nodes, over the
  // server's 10 million (docs/protocol.md, plan): -32602 naming planning.resolution_m.
  await page.fill('#plan-res', '0.5');
  const n = await page.evaluate(() => window.helio.plans);
  await page.click('#plan-run');
  await page.waitForFunction((k) => window.helio.plans > k, n, { timeout: 60000 });
  const err = await page.evaluate(() => window.helio.planError);
  assert.ok(err && err.includes('-32602') && err.includes('resolution_m'), err);
  assert.equal(await page.locator('#plan-summary').textContent(), err);
  await page.fill('#plan-res', '8');
  assert.deepEqual(errors, []);
});

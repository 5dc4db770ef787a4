// (d) The replay of the fixture's `helio simulate` run (berlin_dynamic, hybrid mode) plays to
// its end and shows every mode switch of the run's log: those of replay.json, and the mode
// changes read from steps.csv (the same run's per-step log, written separately).
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import fs from 'node:fs';
import path from 'node:path';
import { fixturePaths, startServe, screenshotPath, SLOTS_QUERY } from './fixture.mjs';
import { startViewer } from './browser.mjs';

const fx = fixturePaths();
let v;
before(async () => {
  v = await startViewer(startServe, fx.bundle, ['--atlas', fx.atlas, '--replay', fx.sim], { query: SLOTS_QUERY });
});
after(async () => { if (v) assert.equal(await v.close(), 0); });

// Mode changes between consecutive rows of steps.csv: [t_s, from, to].
function csvSwitches() {
  const lines = fs.readFileSync(path.join(fx.sim, 'steps.csv'), 'utf8').trim().split('\n');
  const head = lines[0].split(','), ti = head.indexOf('t'), mi = head.indexOf('mode');
  const out = [];
  let prev = null;
  for (const l of lines.slice(1)) {
    const c = l.split(',');
    if (prev !== null && c[mi] !== prev) out.push([Number(c[ti]), prev, c[mi]]);
    prev = c[mi];
  }
  return { out, last: Number(lines[lines.length - 1].split(',')[ti]) };
}

test('the replay plays to its end and shows the mode switches of the log', async () => {
  const { page, errors } = v;
  const file = JSON.parse(fs.readFileSync(path.join(fx.sim, 'replay.json'), 'utf8'));
  const csv = csvSwitches();
  assert.ok(csv.out.length >= 2, `the run switches mode (${csv.out.length} switches)`);
  assert.equal(file.mode_switches.length, csv.out.length);
  file.mode_switches.forEach((s, i) => {
    assert.ok(Math.abs(s.t_s - csv.out[i][0]) < 1e-3, `switch ${i} time`);
    assert.deepEqual([s.from, s.to], csv.out[i].slice(1));
  });

  await page.evaluate(() => window.helio.topDown());
  assert.equal(await page.evaluate(() => window.helio.replay.loaded), true);
  assert.deepEqual(await page.evaluate(() => window.helio.replay.switchesShown), []);
  await page.selectOption('#replay-speed', '16');
  await page.click('#replay-play');
  // Pause half way (at 16x: a slow software-rendered frame moves the clock by a few seconds): the clock stops, the first switches are shown, the later ones not yet.
  const mid = csv.out[Math.floor(csv.out.length / 2)][0];
  await page.waitForFunction((t) => window.helio.replay.t >= t, mid, { timeout: 60000 });
  await page.click('#replay-pause');
  const tPause = await page.evaluate(() => window.helio.replay.t);
  await new Promise((r) => setTimeout(r, 500));
  assert.equal(await page.evaluate(() => window.helio.replay.t), tPause, 'paused');
  const shownMid = await page.evaluate(() => window.helio.replay.switchesShown.length);
  assert.equal(shownMid, csv.out.filter((s) => s[0] <= tPause).length);
  assert.ok(shownMid < csv.out.length);
  await page.screenshot({ path: screenshotPath('replay_paused') });

  await page.selectOption('#replay-speed', '64');
  await page.click('#replay-play');
  await page.waitForFunction(() => window.helio.replay.ended, null, { timeout: 90000 });
  const r = await page.evaluate(() => ({ t: window.helio.replay.t, shown: window.helio.replay.switchesShown, playing: window.helio.replay.playing }));
  await page.screenshot({ path: screenshotPath('replay_end') });
  assert.equal(r.playing, false);
  assert.ok(Math.abs(r.t - csv.last) < 1e-3, `ended at ${r.t} s, the log ends at ${csv.last} s`);
  assert.equal(r.shown.length, csv.out.length);
  r.shown.forEach((s, i) => {
    assert.ok(Math.abs(s.t_s - csv.out[i][0]) < 1e-3);
    assert.deepEqual([s.from, s.to], csv.out[i].slice(1));
  });
  // The panel lists them, one line each, in order.
  const items = await page.locator('#replay-switches li').allTextContents();
  assert.equal(items.length, csv.out.length);
  items.forEach((text, i) => assert.ok(text.includes(`${csv.out[i][1]} → ${csv.out[i][2]}`), text));

  // The scrubber goes back: before the first switch nothing is shown.
  await page.locator('#replay-scrubber').fill(String(csv.out[0][0] / 2));
  assert.equal(await page.evaluate(() => window.helio.replay.switchesShown.length), 0);
  assert.deepEqual(errors, []);
});
